#pragma once

// What the agent knows of its robot: the sensors and the drive. A real robot, or the
// simulator's, implements it; the agent sees nothing else of the world.

#include <string>
#include <vector>

#include "himm/common/raw_image.h"
#include "himm/common/types.h"

namespace himm::agent {

// One detection of an open-vocabulary detector with an attribute head.
struct Detection {
  std::string category;  // "sofa"
  std::string colour;    // "red"; may be empty
  float score = 0;
  Box2D box;  // pixels
};

// One sensor frame.
struct Frame {
  int64_t stamp_ns = 0;
  Pose pose;  // camera pose as the robot's localisation estimates it, environment frame
  Intrinsics intrinsics;
  RawImage bgr;      // kBgr8
  RawImage depth_m;  // kDepth32F metres, 0 = no reading
  std::vector<Detection> detections;
  // A place classifier's reading of the room the camera is in ("kitchen").
  std::string room;
  float room_score = 0;
};

struct MotionResult {
  double moved = 0;     // metres the drive reports
  bool bumped = false;  // the bumper stopped the motion
};

class Robot {
 public:
  virtual ~Robot() = default;
  virtual Frame Sense() = 0;
  // Turns in place by `turn` radians (counter-clockwise), then drives `forward` metres.
  virtual MotionResult Move(double turn, double forward) = 0;
};

}  // namespace himm::agent
