<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>himm_msgs</name>
  <version>0.1.0</version>
  <description>Messages, services and actions of the himm memory server (himmd), for ROS 2
    nodes. The same CDR as himm's own IDL (idl/himm_msgs), so ROS 2 nodes on rmw_fastrtps
    and rmw_cyclonedds call himmd's services and actions directly.</description>
  <maintainer email="dev@himm.dev">himm developers</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>action_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
