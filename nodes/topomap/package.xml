<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>navid_topomap_node</name>
  <version>0.1.0</version>
  <description>Topological-map localisation as a ROS 2 node: camera frames -> closest node, subgoal image, goal reached</description>
  <maintainer email="navid@example.invalid">navid maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>tf2_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>std_msgs</depend>
  <depend>diagnostic_msgs</depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
