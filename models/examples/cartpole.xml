<!-- A cart on a rail with a hinged pole: ferrogym's smallest example model (written for
     ferrogym; dimensions chosen to resemble the classic cart-pole: 1 kg cart, 0.1 kg, 1 m pole). -->
<mujoco model="cartpole">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="RK4"/>
  <!-- No geom of the cart or pole collides (contype/conaffinity 0) and one joint is limited: at
       most a few constraint rows. MuJoCo 2.2.2's defaults (100 contacts, 500 rows) would reserve
       12.6 MiB of mjData per env, mostly a stack of 5·njmax²; these keep it under 0.2 MiB. -->
  <size nconmax="10" njmax="50"/>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1" pos="0 0 -0.5"/>
    <geom name="rail" type="capsule" fromto="-2.5 0 0 2.5 0 0" size="0.02" contype="0" conaffinity="0"/>
    <body name="cart" pos="0 0 0">
      <joint name="slider" type="slide" axis="1 0 0" limited="true" range="-2.4 2.4" damping="0.05"/>
      <geom name="cart" type="box" size="0.2 0.15 0.08" mass="1" contype="0" conaffinity="0"/>
      <body name="pole" pos="0 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0" damping="0.005"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 1" size="0.03" mass="0.1" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="slider" gear="10" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
