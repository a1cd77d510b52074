<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600">
  <ForceSet name="leg_actuators">
    <objects>
      <CoordinateActuator name="residual_tilt">
        <coordinate>pelvis_tilt</coordinate>
        <optimal_force>100</optimal_force>
      </CoordinateActuator>
      <CoordinateActuator name="residual_ty">
        <coordinate>pelvis_ty</coordinate>
        <optimal_force>100</optimal_force>
      </CoordinateActuator>
      <PointActuator name="residual_fx">
        <body>pelvis</body>
        <point>0 0 0</point>
        <point_is_global>false</point_is_global>
        <direction>1 0 0</direction>
        <force_is_global>true</force_is_global>
        <optimal_force>100</optimal_force>
      </PointActuator>
      <CoordinateActuator name="reserve_hip_flexion">
        <coordinate>hip_flexion</coordinate>
        <optimal_force>10</optimal_force>
      </CoordinateActuator>
      <CoordinateActuator name="reserve_knee_angle">
        <coordinate>knee_angle</coordinate>
        <optimal_force>10</optimal_force>
      </CoordinateActuator>
      <CoordinateActuator name="reserve_ankle_angle">
        <coordinate>ankle_angle</coordinate>
        <optimal_force>10</optimal_force>
      </CoordinateActuator>
    </objects>
  </ForceSet>
</OpenSimDocument>
