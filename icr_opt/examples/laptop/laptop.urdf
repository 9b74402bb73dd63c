<?xml version="1.0"?>
<!-- A laptop: a base, a lid on a hinge along the base's back edge (open about 109 degrees at
     hinge = 0; hinge = 1.9 closes it), two rubber feet fixed under the base. Lengths in metres.
     Shipped with icr_opt as an example of an articulated URDF object (see docs/urdf.md). -->
<robot name="laptop">
  <link name="base">
    <visual><geometry><mesh filename="meshes/base.obj"/></geometry></visual>
    <collision><geometry><mesh filename="meshes/base.obj"/></geometry></collision>
  </link>
  <link name="lid">
    <collision><geometry><mesh filename="meshes/lid.obj"/></geometry></collision>
  </link>
  <link name="feet">
    <collision><origin xyz="-0.12 0.08 -0.002"/><geometry><cylinder radius="0.008" length="0.004"/></geometry></collision>
    <collision><origin xyz="0.12 0.08 -0.002"/><geometry><cylinder radius="0.008" length="0.004"/></geometry></collision>
  </link>
  <joint name="hinge" type="revolute">
    <parent link="base"/>
    <child link="lid"/>
    <origin xyz="0 0.11 0.02" rpy="-1.9 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.9" effort="1" velocity="1"/>
  </joint>
  <joint name="feet_mount" type="fixed">
    <parent link="base"/>
    <child link="feet"/>
  </joint>
</robot>
