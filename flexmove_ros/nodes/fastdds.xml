<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS defaults for flexmove_ros's processes (qos.deep_queues): a reader or writer holds at most
     max_samples (Fast DDS's default 5000, 3.3 s at 1.5 kHz) whatever the ROS depth asks for; these let the
     kilohertz topics' depth of 15000 (10 s) hold.  Only what ROS QoS does not set comes from here. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="flexmove_deep_writer" is_default_profile="true">
    <topic>
      <resourceLimitsQos>
        <max_samples>20000</max_samples>
        <max_instances>1</max_instances>
        <max_samples_per_instance>20000</max_samples_per_instance>
      </resourceLimitsQos>
    </topic>
  </data_writer>
  <data_reader profile_name="flexmove_deep_reader" is_default_profile="true">
    <topic>
      <resourceLimitsQos>
        <max_samples>20000</max_samples>
        <max_instances>1</max_instances>
        <max_samples_per_instance>20000</max_samples_per_instance>
      </resourceLimitsQos>
    </topic>
  </data_reader>
</profiles>
