<mujoco model="cassie">
  <compiler angle="radian"/>

  <option timestep="0.0005"/>

  <size nkey="1"/>

  <default>
    <geom contype="0" conaffinity="0" condim="1" solref="0.005 1"/>

    <equality solref="0.005 1"/>
    <default class="visual">
      <geom type="capsule" group="2" rgba="0.85 0.55 0.15 1"/>
    </default>
    <default class="collision">
      <geom contype="1" group="3" rgba="0.2 0.5 0.9 0.5"/>
      <default class="collision_left">
        <geom contype="2" conaffinity="4"/>
      </default>
      <default class="collision_right">
        <geom contype="4" conaffinity="2"/>
      </default>
    </default>
  </default>

  <worldbody>
    <geom name="floor" size="0 0 0.05" pos="0 0 -0.5" type="plane" conaffinity="15" condim="3" rgba="0.6 0.6 0.6 1"/>
    <geom name="stone_0" size="0.5 0.7 0.1" pos="-0.15 0 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_1" size="0.5 0.7 0.1" pos="3.35 0 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_2" size="0.15 0.15 0.1" pos="0.6 -0.8 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_3" size="0.15 0.15 0.1" pos="0.6 -0.4 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_4" size="0.15 0.15 0.1" pos="0.6 0 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_5" size="0.15 0.15 0.1" pos="0.6 0.4 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_6" size="0.15 0.15 0.1" pos="0.6 0.8 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_7" size="0.15 0.15 0.1" pos="1 -0.8 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_8" size="0.15 0.15 0.1" pos="1 -0.4 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_9" size="0.15 0.15 0.1" pos="1 0 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_10" size="0.15 0.15 0.1" pos="1 0.4 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_11" size="0.15 0.15 0.1" pos="1 0.8 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_12" size="0.15 0.15 0.1" pos="1.4 -0.8 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_13" size="0.15 0.15 0.1" pos="1.4 -0.4 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_14" size="0.15 0.15 0.1" pos="1.4 0 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_15" size="0.15 0.15 0.1" pos="1.4 0.4 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_16" size="0.15 0.15 0.1" pos="1.4 0.8 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_17" size="0.15 0.15 0.1" pos="1.8 -0.8 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_18" size="0.15 0.15 0.1" pos="1.8 -0.4 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_19" size="0.15 0.15 0.1" pos="1.8 0 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_20" size="0.15 0.15 0.1" pos="1.8 0.4 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_21" size="0.15 0.15 0.1" pos="1.8 0.8 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_22" size="0.15 0.15 0.1" pos="2.2 -0.8 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_23" size="0.15 0.15 0.1" pos="2.2 -0.4 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_24" size="0.15 0.15 0.1" pos="2.2 0 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_25" size="0.15 0.15 0.1" pos="2.2 0.4 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_26" size="0.15 0.15 0.1" pos="2.2 0.8 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_27" size="0.15 0.15 0.1" pos="2.6 -0.8 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_28" size="0.15 0.15 0.1" pos="2.6 -0.4 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_29" size="0.15 0.15 0.1" pos="2.6 0 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_30" size="0.15 0.15 0.1" pos="2.6 0.4 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <geom name="stone_31" size="0.15 0.15 0.1" pos="2.6 0.8 -0.1" type="box" conaffinity="15" condim="3" rgba="0.55 0.5 0.45 1"/>
    <light name="sun" pos="0 0 4" type="directional"/>
    <body name="pelvis" pos="0 0 1.0059">
      <inertial pos="0.05066 0.000346 0.02841" quat="0.41355 0.418369 -0.574939 0.568674" mass="10.33" diaginertia="0.0863165 0.0857691 0.0492174"/>
      <joint name="pelvis" type="free"/>
      <geom class="collision" size="0.15" pos="0.02 0 0.02"/>
      <geom class="visual" size="0.09 0.13 0.07" pos="0.03 0 0.02" type="box"/>
      <site name="imu" size="0.01" pos="0.03155 0 -0.07996"/>
      <camera name="track" quat="0.707107 0.707107 0 0" pos="0 -3 0.3" mode="track"/>
      <body name="left_hip_roll" pos="0.021 0.135 0" quat="0.707107 0 0.707107 0">
        <inertial pos="-0.01793 0.0001 -0.04428" quat="0.973759 -0.00445531 0.226405 -0.0226678" mass="1.82" diaginertia="0.00384401 0.0037929 0.0017221"/>
        <joint name="left_hip_roll" range="-0.261799 0.392699" armature="0.038125" damping="1" limited="true"/>
        <geom class="visual" size="0.02 0.035" pos="0 0 -0.035"/>
        <body name="left_hip_yaw" pos="0 0 -0.07" quat="0.707107 0 -0.707107 0">
          <inertial pos="0 -1e-05 -0.034277" quat="0.707067 -5.92565e-05 -4.94808e-05 0.707146" mass="1.171" diaginertia="0.002803 0.002443 0.000842"/>
          <joint name="left_hip_yaw" range="-0.392699 0.392699" armature="0.038125" damping="1" limited="true"/>
          <geom class="visual" size="0.02 0.045" pos="0 0 -0.045"/>
          <body name="left_hip_pitch" pos="0 0 -0.09" quat="-0.5 -0.5 -0.5 0.5">
            <inertial pos="0.05946 5e-05 -0.03581" quat="0.00152796 0.70597 0.0115345 0.708146" mass="5.52" diaginertia="0.0302574 0.0297176 0.010894"/>
            <joint name="left_hip_pitch" range="-0.872665 1.39626" armature="0.09344" damping="1" limited="true"/>
            <geom class="collision" size="0.08 0.0600422" pos="0.06 0 -0.03775" quat="0.693731 0 -0.720234 0" type="capsule"/>
            <geom class="visual" size="0.02 0.0225" pos="0 0 0.0225" quat="0 1 0 0"/>
            <geom class="visual" size="0.02 0.0600422" pos="0.06 0 0.00225" quat="0.693731 0 -0.720234 0"/>
            <body name="left_achilles_rod" pos="0 0 0.045" quat="0.946514 -0.0145065 0.042981 -0.319458">
              <inertial pos="0.24719 0 0" quat="-2.90192e-06 0.707106 2.99688e-06 0.707108" mass="0.1567" diaginertia="0.004488 0.004487 3.754e-06"/>
              <joint name="left_achilles_rod" type="ball" damping="0.01"/>
              <geom class="visual" size="0.02 0.2506" pos="0.2506 0 0" quat="0.707107 0 -0.707107 0"/>
            </body>
            <body name="left_knee" pos="0.12 0 0.0045" quat="0.92388 0 0 -0.382683">
              <inertial pos="0.023 0.03207 -0.002181" quat="0.605859 0.340689 -0.638782 0.329883" mass="0.7578" diaginertia="0.00216699 0.00163747 0.000768734"/>
              <joint name="left_knee" range="-2.86234 -0.645772" ref="-0.785398" armature="0.09344" damping="1" limited="true"/>
              <geom class="visual" size="0.02 0.05117" pos="0.03034 0.041205 0" quat="0.707107 0.569403 -0.419262 0"/>
              <geom class="visual" size="0.02 0.0385025" pos="0.03034 0.023705 0" quat="0.707107 0.435347 -0.557201 0"/>
              <body name="left_knee_spring" pos="0.06068 0.08241 0">
                <inertial pos="0.0836 0.0034 0" quat="0.504747 0.504747 0.495207 0.495207" mass="0.186" diaginertia="0.000412181 0.0003669 5.20189e-05"/>
              </body>
              <body name="left_shin" pos="0.06068 0.04741 0">
                <inertial pos="0.18338 0.001169 0.0002123" quat="0.500642 0.491981 0.508669 0.498566" mass="0.577" diaginertia="0.0147311 0.014707 0.000356291"/>
                <joint name="left_shin" stiffness="1500" range="-0.349066 0.349066" damping="0.1" limited="true"/>
                <geom class="collision_left" size="0.04 0.21761" pos="0.21738 0.01 0" quat="0.707107 0.0324942 -0.70636 0" type="capsule"/>
                <geom class="visual" size="0.02 0.21761" pos="0.21738 0.01 0" quat="0.707107 0.0324942 -0.70636 0"/>
                <body name="left_tarsus" pos="0.43476 0.02 0" quat="0.87462 0 0 0.48481">
                  <inertial pos="0.11046 -0.03058 -0.00131" quat="-0.0204441 0.705009 -0.0329952 0.708135" mass="0.782" diaginertia="0.0136746 0.0135988 0.000387958"/>
                  <joint name="left_tarsus" range="0.872665 2.96706" ref="1.01229" damping="0.1" limited="true"/>
                  <geom class="collision_left" size="0.04 0.210398" pos="0.197655 -0.035295 0.00046" quat="0.707879 -0.0157953 -0.706157 0" type="capsule"/>
                  <geom class="visual" size="0.02 0.0165653" pos="-0.006345 -0.015295 0.00046" quat="0.69722 -0.662143 0.274684 0"/>
                  <geom class="visual" size="0.02 0.0354879" pos="0.029 -0.017 0.011375" quat="0.582867 -0.410931 -0.701 0"/>
                  <geom class="visual" size="0.02 0.204978" pos="0.204 -0.02 0" quat="0.707107 -0.0689934 -0.703733 0"/>
                  <body name="left_heel_spring" pos="-0.01269 -0.03059 0.00092" quat="0.209355 0.0108606 -0.0375558 0.977058">
                    <inertial pos="0.081 0.0022 0" quat="0.509194 0.509145 0.488888 0.492425" mass="0.126" diaginertia="0.000222575 0.000200702 2.9323e-05"/>
                    <joint name="left_heel_spring" stiffness="1250"/>
                  </body>
                  <body name="left_foot_crank" pos="0.058 -0.034 0.02275">
                    <inertial pos="0.00493 2e-05 -0.00215" quat="-0.000325701 0.668237 -0.000197924 0.743948" mass="0.1261" diaginertia="6.37881e-05 4.9621e-05 2.65149e-05"/>
                    <joint name="left_foot_crank" range="-2.44346 -0.523599" damping="1" limited="true"/>
                    <geom class="visual" size="0.02 0.0277829" pos="0.0275 0 -0.003955" quat="0.755762 0 -0.654846 0"/>
                    <body name="left_plantar_rod" pos="0.055 0 -0.00791">
                      <inertial pos="0.17792 0 0" quat="-4.63305e-06 0.707105 4.7087e-06 0.707108" mass="0.1186" diaginertia="0.001775 0.001774 2.779e-06"/>
                      <joint name="left_plantar_rod"/>
                      <geom class="visual" size="0.02 0.17506" pos="0.17506 0 0" quat="0.707107 0 -0.707107 0"/>
                    </body>
                  </body>
                  <body name="left_foot" pos="0.408 -0.04 0">
                    <inertial pos="0.00474 0.02748 -0.00014" quat="0.279268 0.655178 -0.270091 0.647921" mass="0.1498" diaginertia="0.000332627 0.000289071 5.27221e-05"/>
                    <joint name="left_foot" range="-2.44346 -0.523599" armature="0.01225" damping="1" limited="true"/>
                    <geom class="collision_left" size="0.02 0.08" pos="0.0084625 0.041199 0" quat="0.707107 -0.45452 -0.541675 0" type="capsule"/>
                    <site name="left_foot_center" pos="0.0084625 0.041199 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="right_hip_roll" pos="0.021 -0.135 0" quat="0.707107 0 0.707107 0">
        <inertial pos="-0.01793 -0.0001 -0.04428" quat="0.973759 0.00445531 0.226405 0.0226678" mass="1.82" diaginertia="0.00384401 0.0037929 0.0017221"/>
        <joint name="right_hip_roll" range="-0.392699 0.261799" armature="0.038125" damping="1" limited="true"/>
        <geom class="visual" size="0.02 0.035" pos="0 0 -0.035"/>
        <body name="right_hip_yaw" pos="0 0 -0.07" quat="0.707107 0 -0.707107 0">
          <inertial pos="0 1e-05 -0.034277" quat="0.707146 -4.94808e-05 -5.92565e-05 0.707067" mass="1.171" diaginertia="0.002803 0.002443 0.000842"/>
          <joint name="right_hip_yaw" range="-0.392699 0.392699" armature="0.038125" damping="1" limited="true"/>
          <geom class="visual" size="0.02 0.045" pos="0 0 -0.045"/>
          <body name="right_hip_pitch" pos="0 0 -0.09" quat="-0.5 -0.5 -0.5 0.5">
            <inertial pos="0.05946 5e-05 0.03581" quat="-0.0115345 0.708146 -0.00152796 0.70597" mass="5.52" diaginertia="0.0302574 0.0297176 0.010894"/>
            <joint name="right_hip_pitch" range="-0.872665 1.39626" armature="0.09344" damping="1" limited="true"/>
            <geom class="collision" size="0.08 0.0600422" pos="0.06 0 0.03775" quat="0.720234 0 -0.693731 0" type="capsule"/>
            <geom class="visual" size="0.02 0.0225" pos="0 0 -0.0225"/>
            <geom class="visual" size="0.02 0.0600422" pos="0.06 0 -0.00225" quat="0.720234 0 -0.693731 0"/>
            <body name="right_achilles_rod" pos="0 0 -0.045" quat="0.946514 0.0145065 -0.042981 -0.319458">
              <inertial pos="0.24719 0 0" quat="-2.99688e-06 0.707108 2.90192e-06 0.707106" mass="0.1567" diaginertia="0.004488 0.004487 3.754e-06"/>
              <joint name="right_achilles_rod" type="ball" damping="0.01"/>
              <geom class="visual" size="0.02 0.2506" pos="0.2506 0 0" quat="0.707107 0 -0.707107 0"/>
            </body>
            <body name="right_knee" pos="0.12 0 -0.0045" quat="0.92388 0 0 -0.382683">
              <inertial pos="0.023 0.03207 0.002181" quat="0.638782 0.329883 -0.605859 0.340689" mass="0.7578" diaginertia="0.00216699 0.00163747 0.000768734"/>
              <joint name="right_knee" range="-2.86234 -0.645772" ref="-0.785398" armature="0.09344" damping="1" limited="true"/>
              <geom class="visual" size="0.02 0.05117" pos="0.03034 0.041205 0" quat="0.707107 0.569403 -0.419262 0"/>
              <geom class="visual" size="0.02 0.0385025" pos="0.03034 0.023705 0" quat="0.707107 0.435347 -0.557201 0"/>
              <body name="right_knee_spring" pos="0.06068 0.08241 0">
                <inertial pos="0.0836 0.0034 0" quat="0.504747 0.504747 0.495207 0.495207" mass="0.186" diaginertia="0.000412181 0.0003669 5.20189e-05"/>
              </body>
              <body name="right_shin" pos="0.06068 0.04741 0">
                <inertial pos="0.18338 0.001169 -0.0002123" quat="0.491981 0.500642 0.498566 0.508669" mass="0.577" diaginertia="0.0147311 0.014707 0.000356291"/>
                <joint name="right_shin" stiffness="1500" range="-0.349066 0.349066" damping="0.1" limited="true"/>
                <geom class="collision_right" size="0.04 0.21761" pos="0.21738 0.01 0" quat="0.707107 0.0324942 -0.70636 0" type="capsule"/>
                <geom class="visual" size="0.02 0.21761" pos="0.21738 0.01 0" quat="0.707107 0.0324942 -0.70636 0"/>
                <body name="right_tarsus" pos="0.43476 0.02 0" quat="0.87462 0 0 0.48481">
                  <inertial pos="0.11046 -0.03058 0.00131" quat="0.0329952 0.708135 0.0204441 0.705009" mass="0.782" diaginertia="0.0136746 0.0135988 0.000387958"/>
                  <joint name="right_tarsus" range="0.872665 2.96706" ref="1.01229" damping="0.1" limited="true"/>
                  <geom class="collision_right" size="0.04 0.210398" pos="0.197655 -0.035295 -0.00046" quat="0.706333 -0.0158299 -0.707702 0" type="capsule"/>
                  <geom class="visual" size="0.02 0.0165653" pos="-0.006345 -0.015295 -0.00046" quat="0.716857 -0.644004 0.26716 0"/>
                  <geom class="visual" size="0.02 0.0354879" pos="0.029 -0.017 -0.011375" quat="0.812568 -0.294767 -0.502838 0"/>
                  <geom class="visual" size="0.02 0.204978" pos="0.204 -0.02 0" quat="0.707107 -0.0689934 -0.703733 0"/>
                  <body name="right_heel_spring" pos="-0.01269 -0.03059 -0.00092" quat="0.209355 -0.0108606 0.0375558 0.977058">
                    <inertial pos="0.081 0.0022 0" quat="0.509145 0.509194 0.492425 0.488888" mass="0.126" diaginertia="0.000222575 0.000200702 2.9323e-05"/>
                    <joint name="right_heel_spring" stiffness="1250"/>
                  </body>
                  <body name="right_foot_crank" pos="0.058 -0.034 -0.02275">
                    <inertial pos="0.00493 2e-05 0.00215" quat="0.000197924 0.743948 0.000325701 0.668237" mass="0.1261" diaginertia="6.37881e-05 4.9621e-05 2.65149e-05"/>
                    <joint name="right_foot_crank" range="-2.44346 -0.523599" damping="1" limited="true"/>
                    <geom class="visual" size="0.02 0.0277829" pos="0.0275 0 0.003955" quat="0.654846 0 -0.755762 0"/>
                    <body name="right_plantar_rod" pos="0.055 0 0.00791">
                      <inertial pos="0.17792 0 0" quat="-4.7087e-06 0.707108 4.63305e-06 0.707105" mass="0.1186" diaginertia="0.001775 0.001774 2.779e-06"/>
                      <joint name="right_plantar_rod"/>
                      <geom class="visual" size="0.02 0.17506" pos="0.17506 0 0" quat="0.707107 0 -0.707107 0"/>
                    </body>
                  </body>
                  <body name="right_foot" pos="0.408 -0.04 0">
                    <inertial pos="0.00474 0.02748 0.00014" quat="0.270091 0.647921 -0.279268 0.655178" mass="0.1498" diaginertia="0.000332627 0.000289071 5.27221e-05"/>
                    <joint name="right_foot" range="-2.44346 -0.523599" armature="0.01225" damping="1" limited="true"/>
                    <geom class="collision_right" size="0.02 0.08" pos="0.0084625 0.041199 0" quat="0.707107 -0.45452 -0.541675 0" type="capsule"/>
                    <site name="right_foot_center" pos="0.0084625 0.041199 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <connect name="left_plantar_rod_foot" body1="left_plantar_rod" body2="left_foot" anchor="0.35012 0 0"/>
    <connect name="left_achilles_rod_heel_spring" body1="left_achilles_rod" body2="left_heel_spring" anchor="0.5012 0 0"/>
    <connect name="right_plantar_rod_foot" body1="right_plantar_rod" body2="right_foot" anchor="0.35012 0 0"/>
    <connect name="right_achilles_rod_heel_spring" body1="right_achilles_rod" body2="right_heel_spring" anchor="0.5012 0 0"/>
  </equality>

  <actuator>
    <general name="left_hip_roll" joint="left_hip_roll" ctrlrange="-4.5 4.5" ctrllimited="true" gear="25"/>
    <general name="left_hip_yaw" joint="left_hip_yaw" ctrlrange="-4.5 4.5" ctrllimited="true" gear="25"/>
    <general name="left_hip_pitch" joint="left_hip_pitch" ctrlrange="-12.2 12.2" ctrllimited="true" gear="16"/>
    <general name="left_knee" joint="left_knee" ctrlrange="-12.2 12.2" ctrllimited="true" gear="16"/>
    <general name="left_foot" joint="left_foot" ctrlrange="-0.9 0.9" ctrllimited="true" gear="50"/>
    <general name="right_hip_roll" joint="right_hip_roll" ctrlrange="-4.5 4.5" ctrllimited="true" gear="25"/>
    <general name="right_hip_yaw" joint="right_hip_yaw" ctrlrange="-4.5 4.5" ctrllimited="true" gear="25"/>
    <general name="right_hip_pitch" joint="right_hip_pitch" ctrlrange="-12.2 12.2" ctrllimited="true" gear="16"/>
    <general name="right_knee" joint="right_knee" ctrlrange="-12.2 12.2" ctrllimited="true" gear="16"/>
    <general name="right_foot" joint="right_foot" ctrlrange="-0.9 0.9" ctrllimited="true" gear="50"/>
  </actuator>

  <keyframe>
    <key name="standing" qpos="0 0 1.0059 1 0 0 0 0.0045 0 0.4973 0.978728 -0.016417 0.017708 -0.203738 -1.1997 0 1.42671 -0.006896 -1.48882 1.47042 -1.59681 -0.0045 0 0.4973 0.978728 0.016417 -0.017708 -0.203738 -1.1997 0 1.42671 -0.006896 -1.48882 1.47042 -1.59681"/>
  </keyframe>
</mujoco>
