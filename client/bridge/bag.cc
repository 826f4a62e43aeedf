#include "himm/bridge/bag.h"

#include <sqlite3.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <map>
#include <utility>

#include "himm/bridge/mcap.h"

namespace himm::bridge {

namespace {

namespace fs = std::filesystem;

// One .db3 file, open read-only, with its messages statement stepping in recording order.
class Db3File {
 public:
  Db3File() = default;
  Db3File(const Db3File&) = delete;
  Db3File& operator=(const Db3File&) = delete;
  ~Db3File() {
    sqlite3_finalize(messages_);
    sqlite3_close(db_);
  }

  Status Open(const std::string& path) {
    path_ = path;
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
      return Fail("cannot be opened");
    }
    return Status::Ok();
  }

  // The file's topics (id -> topic) and how many messages each has.
  Result<std::map<int64_t, BagTopic>> Topics() {
    std::map<int64_t, BagTopic> out;
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db_, "SELECT id, name, type, serialization_format FROM topics", -1, &st,
                           nullptr) != SQLITE_OK) {
      return Fail("has no rosbag2 topics table");
    }
    int rc;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
      out[sqlite3_column_int64(st, 0)] = {Text(st, 1), Text(st, 2), Text(st, 3), 0, ""};
    }
    sqlite3_finalize(st);
    if (rc != SQLITE_DONE) return Fail("topics cannot be read");
    // Schema 4 on (Iron) keeps each type's definition; older bags have no such table.
    if (sqlite3_prepare_v2(db_,
                           "SELECT topic_type, encoded_message_definition FROM message_definitions "
                           "WHERE encoding = 'ros2msg'",
                           -1, &st, nullptr) == SQLITE_OK) {
      while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        for (auto& [id, t] : out) {
          if (t.type == Text(st, 0)) t.definition = Text(st, 1);
        }
      }
      sqlite3_finalize(st);
      if (rc != SQLITE_DONE) return Fail("message definitions cannot be read");
    }
    if (sqlite3_prepare_v2(db_, "SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id", -1,
                           &st, nullptr) != SQLITE_OK) {
      return Fail("has no rosbag2 messages table");
    }
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
      auto it = out.find(sqlite3_column_int64(st, 0));
      if (it != out.end())
        it->second.message_count = static_cast<uint64_t>(sqlite3_column_int64(st, 1));
    }
    sqlite3_finalize(st);
    if (rc != SQLITE_DONE) return Fail("messages cannot be counted");
    return out;
  }

  Status StartMessages() {
    if (sqlite3_prepare_v2(db_,
                           "SELECT id, topic_id, timestamp, length(data), data FROM messages "
                           "ORDER BY timestamp, id",
                           -1, &messages_, nullptr) != SQLITE_OK) {
      return Fail("messages cannot be read");
    }
    return Status::Ok();
  }

  // The next row: true with its fields, false at the end.
  struct Row {
    int64_t id, topic_id, stamp_ns;
    int64_t bytes;
  };
  Result<bool> Step(Row* row) {
    const int rc = sqlite3_step(messages_);
    if (rc == SQLITE_DONE) return false;
    if (rc != SQLITE_ROW) return Fail("a message cannot be read");
    *row = {sqlite3_column_int64(messages_, 0), sqlite3_column_int64(messages_, 1),
            sqlite3_column_int64(messages_, 2), sqlite3_column_int64(messages_, 3)};
    return true;
  }
  // The current row's data, once Step said its size is within bounds.
  void Data(std::vector<uint8_t>* out) {
    const auto* p = static_cast<const uint8_t*>(sqlite3_column_blob(messages_, 4));
    const int n = sqlite3_column_bytes(messages_, 4);
    out->assign(p, p + (p == nullptr ? 0 : n));
  }

  const std::string& path() const { return path_; }

 private:
  static std::string Text(sqlite3_stmt* st, int col) {
    const auto* t = sqlite3_column_text(st, col);
    return t == nullptr ? std::string() : std::string(reinterpret_cast<const char*>(t));
  }
  Status Fail(const std::string& what) const {
    return Status::InvalidArgument("bag file " + path_ + " " + what + " (" +
                                   (db_ != nullptr ? sqlite3_errmsg(db_) : "no database") +
                                   "): not a rosbag2 SQLite bag?");
  }

  std::string path_;
  sqlite3* db_ = nullptr;
  sqlite3_stmt* messages_ = nullptr;
};

class Db3Bag final : public BagReader {
 public:
  Db3Bag(std::vector<std::string> files, BagOptions options)
      : files_(std::move(files)), options_(options) {}

  // Reads every file's topics (merged by name and type) before the first message.
  Status Open() {
    for (const std::string& f : files_) {
      Db3File file;
      HIMM_RETURN_IF_ERROR(file.Open(f));
      HIMM_ASSIGN_OR_RETURN(auto topics, file.Topics());
      for (auto& [id, t] : topics) {
        if (auto known = FindTopic(topics_, t.name, t.type)) {
          topics_[*known].message_count += t.message_count;
        } else {
          topics_.push_back(t);
        }
      }
    }
    return Status::Ok();
  }

  const std::vector<BagTopic>& topics() const override { return topics_; }
  const std::vector<std::string>& files() const override { return files_; }
  void Rewind() override {
    current_.reset();
    next_file_ = 0;
  }

  Result<bool> Next(BagMessage* out) override {
    while (true) {
      if (!current_) {
        if (next_file_ == files_.size()) return false;
        HIMM_RETURN_IF_ERROR(OpenFile(files_[next_file_++]));
      }
      Db3File::Row row{};
      HIMM_ASSIGN_OR_RETURN(bool more, current_->Step(&row));
      if (!more) {
        current_.reset();
        continue;
      }
      auto topic = ids_.find(row.topic_id);
      if (topic == ids_.end()) {
        return Status::InvalidArgument(
            "bag file " + current_->path() + ": message " + std::to_string(row.id) +
            " names topic id " + std::to_string(row.topic_id) + ", which it does not declare");
      }
      if (row.bytes < 0 || static_cast<uint64_t>(row.bytes) > options_.max_message_bytes) {
        return Status::InvalidArgument(
            "bag file " + current_->path() + ": message " + std::to_string(row.id) + " of " +
            topics_[topic->second].name + " is " + std::to_string(row.bytes) + " bytes, over " +
            std::to_string(options_.max_message_bytes));
      }
      out->topic = topic->second;
      out->stamp_ns = row.stamp_ns;
      current_->Data(&out->data);
      return true;
    }
  }

 private:
  Status OpenFile(const std::string& path) {
    current_ = std::make_unique<Db3File>();
    HIMM_RETURN_IF_ERROR(current_->Open(path));
    HIMM_ASSIGN_OR_RETURN(auto topics, current_->Topics());
    ids_.clear();
    for (const auto& [id, t] : topics) {
      if (auto known = FindTopic(topics_, t.name, t.type)) ids_[id] = *known;
    }
    return current_->StartMessages();
  }

  std::vector<std::string> files_;
  BagOptions options_;
  std::vector<BagTopic> topics_;
  size_t next_file_ = 0;
  std::unique_ptr<Db3File> current_;
  std::map<int64_t, size_t> ids_;  // the current file's topic ids
};

// The storage and files a bag directory's metadata.yaml names.
Result<std::pair<std::string, std::vector<std::string>>> ReadMetadata(const fs::path& dir) {
  const fs::path file = dir / "metadata.yaml";
  YAML::Node info;
  try {
    info = YAML::LoadFile(file.string())["rosbag2_bagfile_information"];
  } catch (const std::exception& e) {
    return Status::InvalidArgument(file.string() + " cannot be read: " + e.what());
  }
  if (!info || !info.IsMap()) {
    return Status::InvalidArgument(file.string() + " has no rosbag2_bagfile_information");
  }
  std::string storage;
  std::vector<std::string> files;
  try {
    storage = info["storage_identifier"].as<std::string>("");
    for (const auto& f : info["relative_file_paths"]) {
      const fs::path rel = f.as<std::string>();
      if (rel.is_absolute() || rel.lexically_normal().string().starts_with("..")) {
        return Status::InvalidArgument(file.string() +
                                       " names a file outside the bag: " + rel.string());
      }
      files.push_back((dir / rel).string());
    }
  } catch (const std::exception& e) {
    return Status::InvalidArgument(file.string() + ": " + e.what());
  }
  if (files.empty()) return Status::InvalidArgument(file.string() + " names no files");
  return std::pair{storage, files};
}

// A single file is MCAP by its magic, whatever its name; anything else is tried as SQLite.
bool StartsWithMcapMagic(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::array<char, mcap::kMagic.size()> head{};
  in.read(head.data(), head.size());
  return in && std::equal(head.begin(), head.end(), mcap::kMagic.begin(),
                          [](char a, uint8_t b) { return static_cast<uint8_t>(a) == b; });
}

}  // namespace

std::optional<size_t> FindTopic(const std::vector<BagTopic>& topics, const std::string& name,
                                const std::string& type) {
  for (size_t i = 0; i < topics.size(); ++i) {
    if (topics[i].name == name && topics[i].type == type) return i;
  }
  return std::nullopt;
}

Result<std::unique_ptr<BagReader>> OpenBag(const std::string& path, const BagOptions& options) {
  std::error_code ec;
  const fs::path p(path);
  if (!fs::exists(p, ec)) return Status::NotFound("no bag at " + path);
  std::string storage;
  std::vector<std::string> files;
  if (fs::is_directory(p, ec)) {
    HIMM_ASSIGN_OR_RETURN(std::tie(storage, files), ReadMetadata(p));
  } else {
    storage = StartsWithMcapMagic(path) ? "mcap" : "sqlite3";
    files = {path};
  }
  if (storage != "sqlite3" && storage != "mcap") {
    return Status::InvalidArgument(path + ": storage '" + storage +
                                   "' is neither sqlite3 nor mcap");
  }
  for (const std::string& f : files) {
    if (!fs::is_regular_file(f, ec)) return Status::NotFound("bag file " + f + " is missing");
  }
  if (storage == "mcap") return mcap::OpenFiles(std::move(files), options);
  auto bag = std::make_unique<Db3Bag>(std::move(files), options);
  HIMM_RETURN_IF_ERROR(bag->Open());
  return std::unique_ptr<BagReader>(std::move(bag));
}

}  // namespace himm::bridge
