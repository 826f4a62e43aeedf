# himmd configuration with every field at its default (himmd --print-config), but for the
# ones the ROS 2 environment decides, left out so that it does: a file sets only what it
# writes. See docs/operations.md for what each field means.
store:
  path: himm.db
  synchronous: full
  busy_timeout_ms: 5000
  write_queue_capacity: 1024
  max_batch: 128
  read_connections: 4
  reserve_bytes: 33554432
dds:
  # domain: from ROS_DOMAIN_ID, else 0 (write it here to pin this server's domain)
  partition: ""
  shm_segment_bytes: 16777216
  socket_buffer_bytes: 4194304
  interfaces: []
  initial_peers: []
  # discovery_servers: from ROS_DISCOVERY_SERVER, else none (multicast discovery)
  transport: udp
  tcp_port: 0
  udp_max_message_bytes: 65500
  max_bytes_per_second: 0
  heartbeat_period_ms: 100
  reply_wait_ms: 2000
  shared_memory: false
  server_discovery_ms: 1000
  allow_other_servers: false
# security: enable, keystore, enclave and strategy come from ROS_SECURITY_ENABLE,
# ROS_SECURITY_KEYSTORE, ROS_SECURITY_ENCLAVE and ROS_SECURITY_STRATEGY (else off, none,
# none, Enforce); write them here to pin them for this server:
# security:
#   enable: true
#   keystore: /etc/himm/keystore
#   enclave: /himm/server
#   strategy: Enforce
regions:                      # regions for observations that came without (docs/ros2.md)
  propose: none               # or remote: ask the reasoner's chat endpoint for them
  queue: 64
  max_regions: 16
views:                        # environments' maps and objects on ROS 2 topics for RViz
  environments: []            # published from the start; others once a reader asks
  frame: map
  period_ms: 1000
workers:
  threads: 4
  queue_capacity: 256
  drain_timeout_ms: 10000
limits:
  max_observation_bytes: 16777216
  max_regions: 256
  max_text_bytes: 65536
  max_trajectory_points: 100000
  quaternion_tolerance: 0.001
  max_id_bytes: 128
  max_request_bytes: 1048576
  max_bulk_request_bytes: 17825792
  max_render_pixels: 8388608
  max_concurrent_renders: 2
  max_coordinate_m: 100000
  max_map_radius_m: 100
  max_image_side: 8192
  min_field_of_view_deg: 1
  max_field_of_view_deg: 170
maps:
  cell_size: 0.10000000000000001
  floor_z: 0
  min_obstacle_height: 0.20000000000000001
  max_obstacle_height: 1.8
  max_depth: 5
  explored_radius: 1.7
  pixel_stride: 0
  min_frontier_cells: 5
  min_unknown_region: 1
  frontier_match_distance: 1
  max_cells_per_side: 4096
  batch: 16
  cache_size: 64
semantic:
  embed_images: true
  image_space: himm-image-v1
  embed_region_labels: true
  compute_region_boxes: true
  region_label_space: himm-text-v1
  min_region_similarity: 0.5
  rule_space: himm-text-v1
  rule_merge_similarity: 0.90000000000000002
index:
  kind: auto
  hnsw_min_vectors: 20000
  hnsw_m: 16
  hnsw_ef_construction: 100
  hnsw_ef_search: 64
  snapshot_dir: ""
  snapshot_interval_s: 300
episodic:
  verify_min_similarity: 0.80000000000000004
  verify_max_distance: 2.5
  explore_min_similarity: 0.80000000000000004
  explored_share: 0.5
  frontier_radius: 1
  d_min: 1.5
  frontier_rule: beyond
reasoner:
  decompose: builtin
  verify_place: builtin
  decide_explore: builtin
  choose_frontiers: builtin
  extract_rules: builtin
  on_remote_failure: fallback
  base_url: http://127.0.0.1:8000/v1
  model: Qwen/Qwen2.5-VL-7B-Instruct
  api_key_env: OPENAI_API_KEY
  timeout_ms: 60000
  max_attempts: 3
  max_concurrency: 4
  prompt_dir: ""
log:
  level: info
  format: text
embedding_spaces:
  - {name: himm-image-v1, dimension: 256, provider: builtin}
  - {name: himm-text-v1, dimension: 256, provider: builtin}
  - {name: clip-vit-b32, dimension: 512, provider: client}
  - {name: minilm-l6-v2, dimension: 384, provider: client}
embedding_endpoints:
  []
