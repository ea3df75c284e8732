<?xml version="1.0"?>
<!-- Kinematic skeleton of a Staubli TX60 on a 3 m linear track, for kincal's FK check of its
     staubli-tx60-track built-in. No meshes, no inertias.

     The TX60 (base_link ... link_6, tool0): the joint origins, axes and limits of the
     ROS-Industrial staubli_tx60_support URDF, staubli_tx60_support/urdf/tx60_macro.xacro in
     github.com/ros-industrial/staubli_experimental (last changed in commit e3a983cd, 2018-03-20),
     transcribed with the xacro's ${radians(...)} limits evaluated. tool0 is link_6 rotated by
     -90 deg and then +90 deg about y (the macro's flange and tool0 frames): link_6 itself.

     The track: a prismatic joint along the world x axis from 0 to 3 m carrying the TX60's
     base_link (its foot) with zero riser height - the layout kincal's built-in describes (a
     generic 3 m rail, not a catalogue product). URDF lengths in metres. -->
<robot name="tx60_on_track_skeleton">
  <link name="world"/><link name="carriage"/>
  <link name="base_link"/><link name="link_1"/><link name="link_2"/><link name="link_3"/>
  <link name="link_4"/><link name="link_5"/><link name="link_6"/><link name="flange"/><link name="tool0"/>
  <joint name="track" type="prismatic"><parent link="world"/><child link="carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="3.0" effort="1000" velocity="1"/></joint>
  <joint name="carriage-base_link" type="fixed"><parent link="carriage"/><child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/></joint>
  <joint name="joint_1" type="revolute"><parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0.375" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="126.0" velocity="7.592182246175334"/></joint>
  <joint name="joint_2" type="revolute"><parent link="link_1"/><child link="link_2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.2252947962927703" upper="2.2252947962927703" effort="71.0" velocity="7.155849933176751"/></joint>
  <joint name="joint_3" type="revolute"><parent link="link_2"/><child link="link_3"/>
    <origin xyz="0 0.02 0.290" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.4870941840919194" upper="2.4870941840919194" effort="38.0" velocity="9.42477796076938"/></joint>
  <joint name="joint_4" type="revolute"><parent link="link_3"/><child link="link_4"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-4.71238898038469" upper="4.71238898038469" effort="7.0" velocity="17.36602605734358"/></joint>
  <joint name="joint_5" type="revolute"><parent link="link_4"/><child link="link_5"/>
    <origin xyz="0 0 0.310" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.138028333693054" upper="2.3125612588924866" effort="8.0" velocity="18.58775653373961"/></joint>
  <joint name="joint_6" type="revolute"><parent link="link_5"/><child link="link_6"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-4.71238898038469" upper="4.71238898038469" effort="2.0" velocity="25.220007691318063"/></joint>
  <joint name="joint_6-flange" type="fixed"><parent link="link_6"/><child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 0"/></joint>
  <joint name="flange-tool0" type="fixed"><parent link="flange"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/></joint>
</robot>
