// The ROS 2 message definitions himm writes as MCAP schemas (ros2msg), from the IDL: the
// fields of each standard type as its .msg file lists them, then each type it uses once.

#include "himm/wire/ros_definition.h"

#include <gtest/gtest.h>

namespace himm::wire {
namespace ros_definition_test {
namespace {

const std::string kRule(80, '=');

TEST(RosDefinitionTest, CameraInfoIsItsMsgFileWithTheTypesItUses) {
  auto text = RosMessageDefinition("sensor_msgs/msg/CameraInfo");
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  // sensor_msgs/msg/CameraInfo.msg, RegionOfInterest.msg, std_msgs/msg/Header.msg and
  // builtin_interfaces/msg/Time.msg, their comments and constants left out.
  EXPECT_EQ(*text,
            "std_msgs/Header header\n"
            "uint32 height\n"
            "uint32 width\n"
            "string distortion_model\n"
            "float64[] d\n"
            "float64[9] k\n"
            "float64[9] r\n"
            "float64[12] p\n"
            "uint32 binning_x\n"
            "uint32 binning_y\n"
            "sensor_msgs/RegionOfInterest roi\n" +
                kRule + "\nMSG: std_msgs/Header\n" +
                "builtin_interfaces/Time stamp\n"
                "string frame_id\n" +
                kRule + "\nMSG: sensor_msgs/RegionOfInterest\n" +
                "uint32 x_offset\n"
                "uint32 y_offset\n"
                "uint32 height\n"
                "uint32 width\n"
                "bool do_rectify\n" +
                kRule + "\nMSG: builtin_interfaces/Time\n" +
                "int32 sec\n"
                "uint32 nanosec\n");
}

TEST(RosDefinitionTest, EachUsedTypeIsDefinedOnce) {
  auto text = RosMessageDefinition("visualization_msgs/msg/MarkerArray");
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  EXPECT_TRUE(text->starts_with("visualization_msgs/Marker[] markers\n"));
  for (const std::string used :
       {"visualization_msgs/Marker", "std_msgs/Header", "std_msgs/ColorRGBA", "geometry_msgs/Pose",
        "geometry_msgs/Point", "builtin_interfaces/Duration", "sensor_msgs/CompressedImage",
        "visualization_msgs/UVCoordinate", "visualization_msgs/MeshFile",
        "builtin_interfaces/Time"}) {
    const std::string line = "MSG: " + used + "\n";
    const auto first = text->find(line);
    EXPECT_NE(first, std::string::npos) << used;
    EXPECT_EQ(text->find(line, first + 1), std::string::npos) << used << " twice";
  }
  EXPECT_NE(text->find("\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\n"),
            std::string::npos);
  EXPECT_EQ(RosMessageDefinition("nav_msgs/msg/OccupancyGrid")->find("int8[] data\n"),
            std::string("std_msgs/Header header\nnav_msgs/MapMetaData info\n").size());
}

TEST(RosDefinitionTest, ATypeTheIdlLacksIsNotFound) {
  EXPECT_EQ(RosMessageDefinition("sensor_msgs/msg/PointCloud2").status().code(), Code::kNotFound);
  EXPECT_EQ(RosMessageDefinition("").status().code(), Code::kNotFound);
}

TEST(RosDefinitionTest, ABagsDefinitionIsComparedFieldByFieldAsTheWireSeesIt) {
  for (const char* type : {"sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo",
                           "vision_msgs/msg/Detection2DArray", "nav_msgs/msg/OccupancyGrid"}) {
    EXPECT_TRUE(CompareRosDefinition(type, *RosMessageDefinition(type)).ok()) << type;
  }
  // As rosbag2 stores tf2_msgs/TFMessage: comments, default values, bare types of the same
  // package, sections in another order.
  const std::string tf =
      "# An array of transforms\n"
      "geometry_msgs/TransformStamped[] transforms\n" +
      kRule + "\nMSG: geometry_msgs/TransformStamped\n" +
      "std_msgs/Header header  # the parent frame and the time\n"
      "string child_frame_id\n"
      "Transform transform\n" +
      kRule + "\nMSG: std_msgs/Header\n" + "builtin_interfaces/Time stamp\nstring frame_id\n" +
      kRule + "\nMSG: geometry_msgs/Transform\n" + "Vector3 translation\nQuaternion rotation\n" +
      kRule + "\nMSG: geometry_msgs/Vector3\n" + "float64 x\nfloat64 y\nfloat64 z\n" + kRule +
      "\nMSG: geometry_msgs/Quaternion\n" + "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n" +
      kRule + "\nMSG: builtin_interfaces/msg/Time\n" +
      "int32 SECONDS_PER_MINUTE=60\nint32 sec\nuint32 nanosec\n";
  EXPECT_TRUE(CompareRosDefinition("tf2_msgs/msg/TFMessage", tf).ok())
      << CompareRosDefinition("tf2_msgs/msg/TFMessage", tf).ToString();

  // vision_msgs before 2.0: a hypothesis with an integer id, not a class name.
  std::string old = *RosMessageDefinition("vision_msgs/msg/Detection2DArray");
  const std::string hypothesis = "MSG: vision_msgs/ObjectHypothesis\nstring class_id\n";
  old.replace(old.find(hypothesis), hypothesis.size(),
              "MSG: vision_msgs/ObjectHypothesis\nint64 id\n");
  const Status refused = CompareRosDefinition("vision_msgs/msg/Detection2DArray", old);
  EXPECT_EQ(refused.code(), Code::kFailedPrecondition);
  EXPECT_NE(refused.message().find("vision_msgs/ObjectHypothesis field 1 is 'int64 id' where "
                                   "himm reads 'string class_id'"),
            std::string::npos)
      << refused.ToString();
  const Status lacking = CompareRosDefinition("tf2_msgs/msg/TFMessage",
                                              "geometry_msgs/TransformStamped[] transforms\n");
  EXPECT_NE(lacking.message().find("does not define geometry_msgs/TransformStamped"),
            std::string::npos)
      << lacking.ToString();
  EXPECT_EQ(CompareRosDefinition("tf2_msgs/msg/TFMessage", "transforms\n").code(),
            Code::kInvalidArgument);
}

}  // namespace
}  // namespace ros_definition_test
}  // namespace himm::wire
