<!-- servicer-sync: a free-flying servicer spacecraft with a 7-DoF arm, and a tumbling target
     satellite (a cylinder with two solar panels), in zero gravity. Written for ferrogym; every
     figure and its source is in models/servicer/README.md. The env sets all poses and velocities
     at reset; the positions below are only a neutral layout. No physical contacts (contype 0):
     the env's collision term is geometric (see src/envs/servicer.rs). -->
<mujoco model="servicer-sync">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.05" gravity="0 0 0" integrator="RK4" density="0" viscosity="0"/>
  <size nconmax="1" njmax="20"/>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.7 0.7 0.75 1"/>
    <!-- armature: reflected rotor inertia of geared joint drives (design value), which also keeps
         the dynamics well conditioned when two roll axes line up (j2, j4 or j6 near 0). -->
    <joint type="hinge" damping="0" armature="2" limited="true"/>
  </default>
  <worldbody>
    <!-- Servicer: 1.5 m cube bus, 500 kg, uniform-cube inertia m s²/6. -->
    <body name="servicer" pos="0 0 5" quat="0.70710678 0 -0.70710678 0">
      <freejoint name="servicer_free"/>
      <inertial pos="0 0 0" mass="500" diaginertia="187.5 187.5 187.5"/>
      <geom name="bus" type="box" size="0.75 0.75 0.75" rgba="0.8 0.7 0.3 1"/>
      <!-- The arm: S-R-S layout (roll, pitch, roll, pitch, roll, pitch, roll), mounted on the
           bus's +x face, straight along +x at zero angles. Rods of radius 0.08 m: inertia
           m L²/12 across, m r²/2 along. -->
      <body name="link1" pos="0.75 0 0">
        <joint name="j1" axis="1 0 0" range="-2.967 2.967"/>
        <inertial pos="0.125 0 0" mass="15" diaginertia="0.048 0.078 0.078"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.08"/>
        <body name="link2" pos="0.25 0 0">
          <joint name="j2" axis="0 1 0" range="-2.094 2.094"/>
          <inertial pos="0.075 0 0" mass="10" diaginertia="0.032 0.019 0.019"/>
          <geom type="capsule" fromto="0 0 0 0.15 0 0" size="0.08"/>
          <body name="link3" pos="0.15 0 0">
            <joint name="j3" axis="1 0 0" range="-2.967 2.967"/>
            <inertial pos="0.8 0 0" mass="30" diaginertia="0.096 6.4 6.4"/>
            <geom type="capsule" fromto="0 0 0 1.6 0 0" size="0.08"/>
            <body name="link4" pos="1.6 0 0">
              <joint name="j4" axis="0 1 0" range="-2.094 2.094"/>
              <inertial pos="0.075 0 0" mass="10" diaginertia="0.032 0.019 0.019"/>
              <geom type="capsule" fromto="0 0 0 0.15 0 0" size="0.08"/>
              <body name="link5" pos="0.15 0 0">
                <joint name="j5" axis="1 0 0" range="-2.967 2.967"/>
                <inertial pos="0.8 0 0" mass="30" diaginertia="0.096 6.4 6.4"/>
                <geom type="capsule" fromto="0 0 0 1.6 0 0" size="0.08"/>
                <body name="link6" pos="1.6 0 0">
                  <joint name="j6" axis="0 1 0" range="-2.094 2.094"/>
                  <inertial pos="0.075 0 0" mass="8" diaginertia="0.026 0.015 0.015"/>
                  <geom type="capsule" fromto="0 0 0 0.15 0 0" size="0.08"/>
                  <body name="link7" pos="0.15 0 0">
                    <joint name="j7" axis="1 0 0" range="-2.967 2.967"/>
                    <inertial pos="0.15 0 0" mass="8" diaginertia="0.026 0.06 0.06"/>
                    <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.06" rgba="0.9 0.3 0.3 1"/>
                    <site name="ee" pos="0.3 0 0" size="0.03"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <!-- Target: cylinder r 0.5 m, h 0.6 m, 800 kg, axis z (the major-inertia axis); two 30 kg
         panels 2 m × 1 m × 0.02 m along ±x, centres 1.5 m out. Principal inertia (kg m²):
         x 79.002 (minor), y 229.002 (intermediate), z 260 (major). -->
    <body name="target" pos="0 0 0">
      <freejoint name="target_free"/>
      <inertial pos="0 0 0" mass="860" diaginertia="79.002 229.002 260"/>
      <geom name="target_body" type="cylinder" size="0.5 0.3" rgba="0.5 0.6 0.8 1"/>
      <geom name="panel_pos" type="box" pos="1.5 0 0" size="1.0 0.5 0.01" rgba="0.2 0.3 0.7 1"/>
      <geom name="panel_neg" type="box" pos="-1.5 0 0" size="1.0 0.5 0.01" rgba="0.2 0.3 0.7 1"/>
      <site name="target_face_pos" pos="0 0 0.3" size="0.02"/>
      <site name="target_face_neg" pos="0 0 -0.3" size="0.02"/>
    </body>
  </worldbody>
</mujoco>
