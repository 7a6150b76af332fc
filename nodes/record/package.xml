<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>navid_record</name>
  <version>0.1.0</version>
  <description>Records DDS topics of any type to MCAP with rosbag2 conventions</description>
  <maintainer email="navid@example.invalid">navid maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>sensor_msgs</depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
