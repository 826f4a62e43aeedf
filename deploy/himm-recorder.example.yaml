# himm-recorder's configuration (docs/ros2.md): a RealSense-style driver with depth aligned
# to colour, a localisation stack publishing /tf, himmd on another host. Every key is
# optional but environment_id; `himmctl import-bag --config` reads the same file.
robot_id: tb4-02
environment_id: flat-3
map_frame: map
topics:
  colour: /camera/color/image_raw            # ends in /compressed: image_transport's JPEG
  depth: /camera/aligned_depth_to_color/image_raw
  camera_info: /camera/color/camera_info
  depth_camera_info: /camera/depth/camera_info  # for depth that is not aligned to colour
  detections: ""                             # a vision_msgs/Detection2DArray topic, if any
  tf: /tf
  tf_static: /tf_static
keyframes:
  max_skew_ms: 20          # colour and depth at most this far apart pair
  min_interval_s: 0.2
  max_interval_s: 2
  min_translation_m: 0.25
  min_rotation_deg: 15
recorder:
  begin: start             # or service: record from a call of <services>/begin_episode
  services: /himm_recorder # std_srvs/srv/Trigger begin_episode and end_episode; "" for none
  idle_timeout_s: 60       # an episode ends after this long without frames
  hold_ms: 300             # how long a frame waits for its /tf
  queue: 64
  window: 8
  diagnostics_period_s: 1
regions:                   # regions from a served vision-language model, for a robot
  propose: none            # without a detector: remote asks base_url (docs/ros2.md)
  base_url: http://127.0.0.1:8000/v1
  model: Qwen/Qwen2.5-VL-7B-Instruct
  wait_ms: 30000           # how long a keyframe waits for its regions
ros:                       # the robot's own topics (its ROS_DOMAIN_ID by default)
  domain: 0
himm:                      # how to reach himmd: the fields of himmd.yaml's dds section
  domain: 0
  initial_peers: [192.168.1.10]
  security:
    enable: false
    keystore: /etc/himm/keystore
    enclave: /himm/robots/tb4-02
