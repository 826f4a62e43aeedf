// node read_mcap.mjs FILE: reads an MCAP file himm wrote with readers that are not himm's,
// and prints what it found as JSON on stdout.
//
// The file is read twice: front to back by @mcap/core's stream reader, which checks the
// magic, every record's framing, the chunks' CRCs and that the file ends in a footer; and
// through its summary and indexes by @mcap/core's indexed reader (footer, summary CRC,
// chunk indexes, message indexes). Each channel's schema is parsed as a ROS 2 message
// definition by @foxglove/rosmsg and every message decoded with it by
// @foxglove/rosmsg2-serialization. Exit code 1 with the reason on stderr when any of it fails.
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import { readFile } from "node:fs/promises";

const file = process.argv[2];
const bytes = new Uint8Array(await readFile(file));
const decompressHandlers = await loadDecompressHandlers();

// Front to back: the record types in file order.
const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
stream.append(bytes);
const opcodes = [];
for (let record; (record = stream.nextRecord()) !== undefined; ) opcodes.push(record.type);
if (!stream.done()) throw new Error("the stream reader did not reach the end of the file");

// Through the index.
const readable = {
  size: async () => BigInt(bytes.byteLength),
  read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
};
const indexed = await McapIndexedReader.Initialize({ readable, decompressHandlers });
const readers = new Map();
const topics = {};
for (const channel of indexed.channelsById.values()) {
  const schema = indexed.schemasById.get(channel.schemaId);
  const definition = new TextDecoder().decode(schema.data);
  readers.set(channel.id, new MessageReader(parse(definition, { ros2: true })));
  topics[channel.topic] = {
    type: schema.name,
    schema_encoding: schema.encoding,
    message_encoding: channel.messageEncoding,
    count: 0,
    first: null,
    last: null,
  };
}

// Decoded messages as JSON: typed arrays as plain arrays, bigints as numbers.
const plain = (value) =>
  JSON.parse(
    JSON.stringify(value, (_, v) =>
      typeof v === "bigint" ? Number(v) : ArrayBuffer.isView(v) ? Array.from(v) : v,
    ),
  );
for await (const message of indexed.readMessages({ validateCrcs: true })) {
  const channel = indexed.channelsById.get(message.channelId);
  const decoded = readers.get(message.channelId).readMessage(message.data);
  const t = topics[channel.topic];
  t.count += 1;
  const summary = plain(decoded);
  // Pixels are not worth printing: their size is.
  if (summary.data !== undefined && Array.isArray(summary.data)) {
    summary.data_length = summary.data.length;
    if (!channel.topic.includes("map")) delete summary.data;
  }
  if (t.first === null) t.first = { log_time: Number(message.logTime), message: summary };
  t.last = { log_time: Number(message.logTime), message: summary };
}
console.log(
  JSON.stringify({
    opcodes,
    profile: indexed.header.profile,
    library: indexed.header.library,
    chunks: indexed.chunkIndexes.length,
    message_count: Number(indexed.statistics?.messageCount ?? -1),
    topics,
  }),
);
