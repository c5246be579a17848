<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant profile of the scenario runner (and of the tests' own observer nodes), loaded through
     FASTRTPS_DEFAULT_PROFILES_FILE in their process only; the nodes keep Fast DDS's defaults.
     The participant announces itself every 0.5 s instead of every 3 s. On these machines a node started after the
     runner was often discovered only at the runner's next periodic announcement, 3-4 s after its start
     (mpc3_monitor.discovery_profile). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="mpc3_quick_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>500000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
