<?xml version="1.0"?>
<!-- robot_ipp's differential-drive sensing robot: 0.40 m x 0.30 m footprint (wheels included),
     two driven wheels (radius 0.05 m, track 0.27 m) on one axle through the base origin and a
     passive ball caster at the rear. The base origin is on the axle, 0.05 m above the floor.
     Friction is set in code (robot_ipp/sim/physics.py): wheels 1.0, caster 0.0. -->
<robot name="ipp_diffbot">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.05 0 0.04"/>
      <mass value="6.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.085" iyz="0" izz="0.125"/>
    </inertial>
    <visual>
      <origin xyz="-0.05 0 0.04"/>
      <geometry><box size="0.40 0.22 0.10"/></geometry>
      <material name="body"><color rgba="0.15 0.35 0.75 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.05 0 0.04"/>
      <geometry><box size="0.40 0.22 0.10"/></geometry>
    </collision>
  </link>

  <link name="left_wheel">
    <inertial>
      <mass value="0.4"/>
      <inertia ixx="0.00028" ixy="0" ixz="0" iyy="0.00028" iyz="0" izz="0.0005"/>
    </inertial>
    <visual>
      <origin rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.05" length="0.03"/></geometry>
      <material name="tyre"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
    <collision>
      <origin rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.05" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.135 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="right_wheel">
    <inertial>
      <mass value="0.4"/>
      <inertia ixx="0.00028" ixy="0" ixz="0" iyy="0.00028" iyz="0" izz="0.0005"/>
    </inertial>
    <visual>
      <origin rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.05" length="0.03"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.05" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.135 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="caster">
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="0.000025" ixy="0" ixz="0" iyy="0.000025" iyz="0" izz="0.000025"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.025"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.025"/></geometry>
    </collision>
  </link>
  <joint name="caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster"/>
    <origin xyz="-0.21 0 -0.025"/>
  </joint>
</robot>
