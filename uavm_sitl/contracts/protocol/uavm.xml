<?xml version="1.0"?>
<!--
  UAV-M dialect: what common.xml lacks for an aerial manipulator.

  Message ids 56000 - 56009 are reserved for this dialect. They collide with no
  message of the dialects bundled with pymavlink (common, development,
  ardupilotmega and everything all.xml includes; tests/unit/protocol/test_ids.py
  checks it). Allocated ranges avoided: 50000-50099 (Herelink / cubepilot),
  52000-52099 (csAirLink), 60000-60099 (storm32, AVSSUAS); all.xml hands out new
  public ranges upwards from 52100, so 56000 leaves room below and above.

  MAV_CMD values 56000 - 56009 are reserved for this dialect's commands (mavgen
  merges them into common.xml's MAV_CMD). They collide with no MAV_CMD of the
  bundled dialects, which use up to 32000 (common, development), 40001-43005
  (ardupilotmega) and 60002-60072 (storm32, AVSSUAS); MAV_CMD travels as a uint16
  (COMMAND_LONG, MISSION_ITEM_INT), so values stay below 65536. test_ids.py checks
  every enum entry defined here against the same-named enums of the bundled dialects.

  Frames (docs/architecture.md):
    {f}  fuselage frame at the UAV's CoM, FLU (x forward, y left, z up). This is
         the paper's frame and NOT the FRD body frame of other MAVLink messages:
         end-effector poses stay in the frame the compliance controller uses.
    NED  the MAVLink world frame (x north, y east, z down).
  RPY: R = Rz(yaw) Ry(pitch) Rx(roll), angles in rad.
-->
<mavlink>
  <include>common.xml</include>
  <enums>
    <enum name="MAV_CMD">
      <entry value="56000" name="MAV_CMD_UAVM_EE_SETPOINT" hasLocation="false" isDestination="false">
        <description>Set the end-effector pose set-point x_e^des of the compliance controller (paper, eq. 26) in the fuselage frame {f} (FLU, origin at the UAV's CoM; the pose UAVM_EE_SETPOINT carries: position f_r_e/f, orientation the RPY of fR_e = Rz(yaw) Ry(pitch) Rx(roll)) and hold it. The UAV keeps its position set-point meanwhile. As a mission item (frame MAV_FRAME_MISSION) it completes Hold seconds of simulation time after it is applied, whether or not the pose is reached: a set-point inside a wall never is. In MISSION_ITEM_INT and COMMAND_INT, x and y (params 5, 6) carry metres * 1e4, as MISSION_ITEM_INT defines for local frames; in MISSION_ITEM and COMMAND_LONG, metres. The vehicle checks the pose against the arm's reach, joint limits and singularities when it applies it.</description>
        <param index="1" label="Hold" units="s" minValue="0">Time to hold the set-point after it is applied, simulation time (NaN: 0).</param>
        <param index="2" label="Roll" units="rad" minValue="-3.14159265" maxValue="3.14159265">Roll of fR_e (rotation about x of {f}).</param>
        <param index="3" label="Pitch" units="rad" minValue="-1.3962634" maxValue="1.3962634">Pitch of fR_e (rotation about y of {f}, FLU: positive tilts the tool's x axis down); within +-80 deg, away from the RPY singularity.</param>
        <param index="4" label="Yaw" units="rad" minValue="-3.14159265" maxValue="3.14159265">Yaw of fR_e (rotation about z of {f}, FLU: positive turns left).</param>
        <param index="5" label="X" units="m" minValue="-2" maxValue="2">End-effector position in {f} (FLU), x: forward (MISSION_ITEM_INT / COMMAND_INT: m * 1e4).</param>
        <param index="6" label="Y" units="m" minValue="-2" maxValue="2">End-effector position in {f} (FLU), y: left (MISSION_ITEM_INT / COMMAND_INT: m * 1e4).</param>
        <param index="7" label="Z" units="m" minValue="-2" maxValue="2">End-effector position in {f} (FLU), z: up.</param>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="56000" name="UAVM_EE_SETPOINT">
      <description>End-effector pose set-point x_e^des of the compliance controller (paper, eq. 26), in the fuselage frame {f} (FLU, origin at the UAV's CoM). Position is f_r_e/f; orientation is the RPY of fR_e with fR_e = Rz(yaw) Ry(pitch) Rx(roll).</description>
      <field type="uint8_t" name="target_system">System ID of the vehicle.</field>
      <field type="uint8_t" name="target_component">Component ID of the vehicle.</field>
      <field type="uint32_t" name="time_boot_ms" units="ms">Timestamp (time since system boot, simulation time).</field>
      <field type="float" name="x" units="m">End-effector position in {f} (FLU), x: forward.</field>
      <field type="float" name="y" units="m">End-effector position in {f} (FLU), y: left.</field>
      <field type="float" name="z" units="m">End-effector position in {f} (FLU), z: up.</field>
      <field type="float" name="roll" units="rad">Roll of fR_e (rotation about x of {f}).</field>
      <field type="float" name="pitch" units="rad">Pitch of fR_e (rotation about y of {f}, FLU: positive tilts the tool's x axis down).</field>
      <field type="float" name="yaw" units="rad">Yaw of fR_e (rotation about z of {f}, FLU: positive turns left).</field>
    </message>
    <message id="56001" name="UAVM_EE_STATE">
      <description>End-effector state: pose x_e and pose rate xdot_e in the fuselage frame {f} (FLU), and the contact force on the end-effector in the world frame NED.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Timestamp (time since system boot, simulation time).</field>
      <field type="float" name="x" units="m">End-effector position in {f} (FLU), x: forward.</field>
      <field type="float" name="y" units="m">End-effector position in {f} (FLU), y: left.</field>
      <field type="float" name="z" units="m">End-effector position in {f} (FLU), z: up.</field>
      <field type="float" name="roll" units="rad">Roll of fR_e, fR_e = Rz(yaw) Ry(pitch) Rx(roll).</field>
      <field type="float" name="pitch" units="rad">Pitch of fR_e.</field>
      <field type="float" name="yaw" units="rad">Yaw of fR_e.</field>
      <field type="float" name="vx" units="m/s">d/dt of x in {f} (FLU).</field>
      <field type="float" name="vy" units="m/s">d/dt of y in {f} (FLU).</field>
      <field type="float" name="vz" units="m/s">d/dt of z in {f} (FLU).</field>
      <field type="float" name="roll_rate" units="rad/s">d/dt of roll (an RPY rate, not an angular velocity component).</field>
      <field type="float" name="pitch_rate" units="rad/s">d/dt of pitch (an RPY rate).</field>
      <field type="float" name="yaw_rate" units="rad/s">d/dt of yaw (an RPY rate).</field>
      <field type="float" name="force_x" units="N">Contact force exerted by the environment on the end-effector, world frame NED, x: north.</field>
      <field type="float" name="force_y" units="N">Contact force, world frame NED, y: east.</field>
      <field type="float" name="force_z" units="N">Contact force, world frame NED, z: down.</field>
      <field type="uint8_t" name="contact">1 while the end-effector touches the environment, else 0.</field>
    </message>
    <message id="56002" name="UAVM_ARM_JOINT_STATE">
      <description>State of the six arm joints a1-a6 (joint 7 is fixed), ordered from the base to the wrist. common.xml has no joint-state message.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Timestamp (time since system boot, simulation time).</field>
      <field type="float[6]" name="position" units="rad">Joint positions q_m, a1-a6.</field>
      <field type="float[6]" name="velocity" units="rad/s">Joint velocities qdot_m, a1-a6.</field>
      <field type="float[6]" name="torque" units="Nm">Commanded joint torques tau_m, a1-a6.</field>
    </message>
  </messages>
</mavlink>
