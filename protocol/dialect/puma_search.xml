<?xml version="1.0"?>
<!--
  The project's MAVLink 2 dialect: MAVLink's common set plus the messages of
  the multi-UAV blind search (ids from 61000 up). This file is the single
  source of the custom messages; protocol/generated/ is produced from it by
  `python -m protocol.generate` and is never edited by hand.
-->
<mavlink>
  <include>common.xml</include>
  <dialect>61</dialect>
  <messages>
    <message id="61000" name="PRIMARY_SENSOR">
      <description>Reading of the downward-looking primary sensor (camera, IR): the scan circle under the vehicle and its fitness, the overlap area with a target over the target's area (paper Eqn 3). Streamed at 5 Hz by default.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Timestamp (time since system boot, simulated time for the simulated fleet).</field>
      <field type="int32_t" name="lat" units="degE7">Latitude of the scan-circle centre (the vehicle's position), WGS-84.</field>
      <field type="int32_t" name="lon" units="degE7">Longitude of the scan-circle centre, WGS-84.</field>
      <field type="float" name="north" units="m">Scan-circle centre, north of the mission origin, local NED frame.</field>
      <field type="float" name="east" units="m">Scan-circle centre, east of the mission origin, local NED frame.</field>
      <field type="float" name="fitness">Overlap area of scan circle and target over the target's area, 0 (nothing seen) to 1 (target wholly inside the scan circle); the largest over all targets.</field>
      <field type="float" name="scan_radius" units="m">Radius of the scan circle on the ground.</field>
    </message>
    <message id="61001" name="PROXIMITY_STATE">
      <description>State of the two forward-looking proximity sensors (port and starboard sectors) and of the reactive obstacle avoidance. Streamed at 5 Hz by default and sent at once on any change of an alert flag.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Timestamp (time since system boot).</field>
      <field type="uint8_t" name="port_alert">1 when an obstacle is inside the port sensor's sector and range, else 0.</field>
      <field type="uint8_t" name="starboard_alert">1 when an obstacle is inside the starboard sensor's sector and range, else 0.</field>
      <field type="float" name="port_range" units="m">Distance to the nearest detection of the port sensor (to the obstacle's edge); NaN when it sees nothing.</field>
      <field type="float" name="starboard_range" units="m">Distance to the nearest detection of the starboard sensor; NaN when it sees nothing.</field>
      <field type="float" name="sensor_range" units="m">Maximum range of each proximity sensor.</field>
      <field type="float" name="heading_offset" units="deg">Heading offset the avoidance adds to the line-of-sight heading command before smoothing: +90 (turn to starboard), -90 (turn to port) or 0.</field>
    </message>
  </messages>
</mavlink>
