<?xml version="1.0" encoding="UTF-8"?>
<!-- c_plant: the rigid-body vehicle of Maithripala & Berg, eqs. (2)-(5), as an independent C model.
     Written for this FMU, not generated from fltrack's interface tables; the value references
     are this FMU's own: a master must map variables by name. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="c_plant"
  guid="{5c0d3e1a-8f2b-4c6e-9a17-2b4d6f8e0c31}"
  description="Rigid body on SO(3) x R^3: thrust along body axis 3, full body torque, constant disturbance acceleration (world frame) and angular acceleration (body frame); independent C implementation (FMI 2.0 Model Exchange and Co-Simulation)."
  author="fltrack project"
  version="1.0"
  generationTool="hand-written C (c_plant/src/c_plant.c)"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">

  <ModelExchange
    modelIdentifier="c_plant"
    needsExecutionTool="false"
    completedIntegratorStepNotNeeded="true"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="c_plant.c"/>
    </SourceFiles>
  </ModelExchange>

  <CoSimulation
    modelIdentifier="c_plant"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="c_plant.c"/>
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="1/s">
      <BaseUnit s="-1"/>
    </Unit>
    <Unit name="N">
      <BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="kg">
      <BaseUnit kg="1"/>
    </Unit>
    <Unit name="kg.m2">
      <BaseUnit kg="1" m="2"/>
    </Unit>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit rad="1" s="-1"/>
    </Unit>
    <Unit name="rad/s2">
      <BaseUnit rad="1" s="-2"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="errors: invalid parameters or inputs, calls in the wrong state, a diverging state"/>
  </LogCategories>

  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.01"/>

  <ModelVariables>
    <!-- outputs (value references 1000-1021) -->
    <ScalarVariable name="o_world[1]" valueReference="1000" description="position of the centre of mass, world frame, x component" causality="output" variability="continuous" initial="calculated"> <!-- index 1 -->
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="o_world[2]" valueReference="1001" description="position of the centre of mass, world frame, y component" causality="output" variability="continuous" initial="calculated"> <!-- index 2 -->
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="o_world[3]" valueReference="1002" description="position of the centre of mass, world frame, z component" causality="output" variability="continuous" initial="calculated"> <!-- index 3 -->
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="R[1,1]" valueReference="1003" description="attitude: entry (1,1) of the rotation from body to world frame (column 1 is body axis 1 in world coordinates)" causality="output" variability="continuous" initial="calculated"> <!-- index 4 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R[1,2]" valueReference="1004" description="attitude: entry (1,2) of the rotation from body to world frame (column 2 is body axis 2 in world coordinates)" causality="output" variability="continuous" initial="calculated"> <!-- index 5 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R[1,3]" valueReference="1005" description="attitude: entry (1,3) of the rotation from body to world frame (column 3 is body axis 3 in world coordinates)" causality="output" variability="continuous" initial="calculated"> <!-- index 6 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R[2,1]" valueReference="1006" description="attitude: entry (2,1) of the rotation from body to world frame (column 1 is body axis 1 in world coordinates)" causality="output" variability="continuous" initial="calculated"> <!-- index 7 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R[2,2]" valueReference="1007" description="attitude: entry (2,2) of the rotation from body to world frame (column 2 is body axis 2 in world coordinates)" causality="output" variability="continuous" initial="calculated"> <!-- index 8 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R[2,3]" valueReference="1008" description="attitude: entry (2,3) of the rotation from body to world frame (column 3 is body axis 3 in world coordinates)" causality="output" variability="continuous" initial="calculated"> <!-- index 9 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R[3,1]" valueReference="1009" description="attitude: entry (3,1) of the rotation from body to world frame (column 1 is body axis 1 in world coordinates)" causality="output" variability="continuous" initial="calculated"> <!-- index 10 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R[3,2]" valueReference="1010" description="attitude: entry (3,2) of the rotation from body to world frame (column 2 is body axis 2 in world coordinates)" causality="output" variability="continuous" initial="calculated"> <!-- index 11 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R[3,3]" valueReference="1011" description="attitude: entry (3,3) of the rotation from body to world frame (column 3 is body axis 3 in world coordinates)" causality="output" variability="continuous" initial="calculated"> <!-- index 12 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="v_world[1]" valueReference="1012" description="velocity of the centre of mass, world frame (R V), x component" causality="output" variability="continuous" initial="calculated"> <!-- index 13 -->
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="v_world[2]" valueReference="1013" description="velocity of the centre of mass, world frame (R V), y component" causality="output" variability="continuous" initial="calculated"> <!-- index 14 -->
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="v_world[3]" valueReference="1014" description="velocity of the centre of mass, world frame (R V), z component" causality="output" variability="continuous" initial="calculated"> <!-- index 15 -->
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="V_body[1]" valueReference="1015" description="velocity of the centre of mass, body frame (R^T do/dt), axis 1" causality="output" variability="continuous" initial="calculated"> <!-- index 16 -->
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="V_body[2]" valueReference="1016" description="velocity of the centre of mass, body frame (R^T do/dt), axis 2" causality="output" variability="continuous" initial="calculated"> <!-- index 17 -->
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="V_body[3]" valueReference="1017" description="velocity of the centre of mass, body frame (R^T do/dt), axis 3" causality="output" variability="continuous" initial="calculated"> <!-- index 18 -->
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="Omega_body[1]" valueReference="1018" description="angular velocity, body frame, axis 1" causality="output" variability="continuous" initial="calculated"> <!-- index 19 -->
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="Omega_body[2]" valueReference="1019" description="angular velocity, body frame, axis 2" causality="output" variability="continuous" initial="calculated"> <!-- index 20 -->
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="Omega_body[3]" valueReference="1020" description="angular velocity, body frame, axis 3" causality="output" variability="continuous" initial="calculated"> <!-- index 21 -->
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="orthonormality_error" valueReference="1021" description="diagnostic: max |R^T R - I| of the attitude (drift off SO(3))" causality="output" variability="continuous" initial="calculated"> <!-- index 22 -->
      <Real unit="1"/>
    </ScalarVariable>
    <!-- inputs (1100-1109) -->
    <ScalarVariable name="thrust" valueReference="1100" description="thrust force along body axis 3 (body frame)" causality="input" variability="continuous"> <!-- index 23 -->
      <Real start="1.0" unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="torque_body[1]" valueReference="1101" description="control torque about body axis 1, body frame" causality="input" variability="continuous"> <!-- index 24 -->
      <Real start="0.0" unit="N.m"/>
    </ScalarVariable>
    <ScalarVariable name="torque_body[2]" valueReference="1102" description="control torque about body axis 2, body frame" causality="input" variability="continuous"> <!-- index 25 -->
      <Real start="0.0" unit="N.m"/>
    </ScalarVariable>
    <ScalarVariable name="torque_body[3]" valueReference="1103" description="control torque about body axis 3, body frame" causality="input" variability="continuous"> <!-- index 26 -->
      <Real start="0.0" unit="N.m"/>
    </ScalarVariable>
    <ScalarVariable name="dist_accel_world[1]" valueReference="1104" description="disturbance force per unit mass (acceleration), world frame, x component" causality="input" variability="continuous"> <!-- index 27 -->
      <Real start="0.0" unit="m/s2"/>
    </ScalarVariable>
    <ScalarVariable name="dist_accel_world[2]" valueReference="1105" description="disturbance force per unit mass (acceleration), world frame, y component" causality="input" variability="continuous"> <!-- index 28 -->
      <Real start="0.0" unit="m/s2"/>
    </ScalarVariable>
    <ScalarVariable name="dist_accel_world[3]" valueReference="1106" description="disturbance force per unit mass (acceleration), world frame, z component" causality="input" variability="continuous"> <!-- index 29 -->
      <Real start="0.0" unit="m/s2"/>
    </ScalarVariable>
    <ScalarVariable name="dist_angaccel_body[1]" valueReference="1107" description="disturbance moment per unit inertia (angular acceleration), body frame, axis 1" causality="input" variability="continuous"> <!-- index 30 -->
      <Real start="0.0" unit="rad/s2"/>
    </ScalarVariable>
    <ScalarVariable name="dist_angaccel_body[2]" valueReference="1108" description="disturbance moment per unit inertia (angular acceleration), body frame, axis 2" causality="input" variability="continuous"> <!-- index 31 -->
      <Real start="0.0" unit="rad/s2"/>
    </ScalarVariable>
    <ScalarVariable name="dist_angaccel_body[3]" valueReference="1109" description="disturbance moment per unit inertia (angular acceleration), body frame, axis 3" causality="input" variability="continuous"> <!-- index 32 -->
      <Real start="0.0" unit="rad/s2"/>
    </ScalarVariable>
    <!-- parameters (1200-1226) -->
    <ScalarVariable name="M" valueReference="1200" description="mass of the vehicle, &gt; 0" causality="parameter" variability="fixed" initial="exact"> <!-- index 33 -->
      <Real start="1.0" unit="kg"/>
    </ScalarVariable>
    <ScalarVariable name="g" valueReference="1201" description="gravitational acceleration; gravity acts along -z of the world frame" causality="parameter" variability="fixed" initial="exact"> <!-- index 34 -->
      <Real start="1.0" unit="m/s2"/>
    </ScalarVariable>
    <ScalarVariable name="I[1,1]" valueReference="1202" description="inertia tensor about the centre of mass, body frame, entry (1,1); the tensor must be positive definite" causality="parameter" variability="fixed" initial="exact"> <!-- index 35 -->
      <Real start="1.0" unit="kg.m2"/>
    </ScalarVariable>
    <ScalarVariable name="I[2,2]" valueReference="1203" description="inertia tensor about the centre of mass, body frame, entry (2,2); the tensor must be positive definite" causality="parameter" variability="fixed" initial="exact"> <!-- index 36 -->
      <Real start="1.0" unit="kg.m2"/>
    </ScalarVariable>
    <ScalarVariable name="I[3,3]" valueReference="1204" description="inertia tensor about the centre of mass, body frame, entry (3,3); the tensor must be positive definite" causality="parameter" variability="fixed" initial="exact"> <!-- index 37 -->
      <Real start="2.0" unit="kg.m2"/>
    </ScalarVariable>
    <ScalarVariable name="I[1,2]" valueReference="1205" description="inertia tensor about the centre of mass, body frame, entry (1,2) (= entry (2,1)); the tensor must be positive definite" causality="parameter" variability="fixed" initial="exact"> <!-- index 38 -->
      <Real start="0.0" unit="kg.m2"/>
    </ScalarVariable>
    <ScalarVariable name="I[1,3]" valueReference="1206" description="inertia tensor about the centre of mass, body frame, entry (1,3) (= entry (3,1)); the tensor must be positive definite" causality="parameter" variability="fixed" initial="exact"> <!-- index 39 -->
      <Real start="0.0" unit="kg.m2"/>
    </ScalarVariable>
    <ScalarVariable name="I[2,3]" valueReference="1207" description="inertia tensor about the centre of mass, body frame, entry (2,3) (= entry (3,2)); the tensor must be positive definite" causality="parameter" variability="fixed" initial="exact"> <!-- index 40 -->
      <Real start="0.0" unit="kg.m2"/>
    </ScalarVariable>
    <ScalarVariable name="max_substep" valueReference="1208" description="co-simulation: largest internal step; a communication step h is integrated in ceil(h/max_substep) equal RK4 substeps, each followed by a projection of R onto SO(3)" causality="parameter" variability="fixed" initial="exact"> <!-- index 41 -->
      <Real start="0.01" unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="R0[1,1]" valueReference="1209" description="initial attitude, entry (1,1) of the body-to-world rotation; must be a rotation matrix (orthonormal to 1e-6, det +1)" causality="parameter" variability="fixed" initial="exact"> <!-- index 42 -->
      <Real start="1.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R0[1,2]" valueReference="1210" description="initial attitude, entry (1,2) of the body-to-world rotation; must be a rotation matrix (orthonormal to 1e-6, det +1)" causality="parameter" variability="fixed" initial="exact"> <!-- index 43 -->
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R0[1,3]" valueReference="1211" description="initial attitude, entry (1,3) of the body-to-world rotation; must be a rotation matrix (orthonormal to 1e-6, det +1)" causality="parameter" variability="fixed" initial="exact"> <!-- index 44 -->
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R0[2,1]" valueReference="1212" description="initial attitude, entry (2,1) of the body-to-world rotation; must be a rotation matrix (orthonormal to 1e-6, det +1)" causality="parameter" variability="fixed" initial="exact"> <!-- index 45 -->
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R0[2,2]" valueReference="1213" description="initial attitude, entry (2,2) of the body-to-world rotation; must be a rotation matrix (orthonormal to 1e-6, det +1)" causality="parameter" variability="fixed" initial="exact"> <!-- index 46 -->
      <Real start="1.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R0[2,3]" valueReference="1214" description="initial attitude, entry (2,3) of the body-to-world rotation; must be a rotation matrix (orthonormal to 1e-6, det +1)" causality="parameter" variability="fixed" initial="exact"> <!-- index 47 -->
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R0[3,1]" valueReference="1215" description="initial attitude, entry (3,1) of the body-to-world rotation; must be a rotation matrix (orthonormal to 1e-6, det +1)" causality="parameter" variability="fixed" initial="exact"> <!-- index 48 -->
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R0[3,2]" valueReference="1216" description="initial attitude, entry (3,2) of the body-to-world rotation; must be a rotation matrix (orthonormal to 1e-6, det +1)" causality="parameter" variability="fixed" initial="exact"> <!-- index 49 -->
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="R0[3,3]" valueReference="1217" description="initial attitude, entry (3,3) of the body-to-world rotation; must be a rotation matrix (orthonormal to 1e-6, det +1)" causality="parameter" variability="fixed" initial="exact"> <!-- index 50 -->
      <Real start="1.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="o0_world[1]" valueReference="1218" description="initial position, world frame, x component" causality="parameter" variability="fixed" initial="exact"> <!-- index 51 -->
      <Real start="0.0" unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="o0_world[2]" valueReference="1219" description="initial position, world frame, y component" causality="parameter" variability="fixed" initial="exact"> <!-- index 52 -->
      <Real start="0.0" unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="o0_world[3]" valueReference="1220" description="initial position, world frame, z component" causality="parameter" variability="fixed" initial="exact"> <!-- index 53 -->
      <Real start="0.0" unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="V0_body[1]" valueReference="1221" description="initial velocity, body frame, axis 1" causality="parameter" variability="fixed" initial="exact"> <!-- index 54 -->
      <Real start="0.0" unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="V0_body[2]" valueReference="1222" description="initial velocity, body frame, axis 2" causality="parameter" variability="fixed" initial="exact"> <!-- index 55 -->
      <Real start="0.0" unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="V0_body[3]" valueReference="1223" description="initial velocity, body frame, axis 3" causality="parameter" variability="fixed" initial="exact"> <!-- index 56 -->
      <Real start="0.0" unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="Omega0_body[1]" valueReference="1224" description="initial angular velocity, body frame, axis 1" causality="parameter" variability="fixed" initial="exact"> <!-- index 57 -->
      <Real start="0.0" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="Omega0_body[2]" valueReference="1225" description="initial angular velocity, body frame, axis 2" causality="parameter" variability="fixed" initial="exact"> <!-- index 58 -->
      <Real start="0.0" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="Omega0_body[3]" valueReference="1226" description="initial angular velocity, body frame, axis 3" causality="parameter" variability="fixed" initial="exact"> <!-- index 59 -->
      <Real start="0.0" unit="rad/s"/>
    </ScalarVariable>
    <!-- continuous states (1300-1317): R row-major, o, V, Omega -->
    <ScalarVariable name="state.R[1,1]" valueReference="1300" description="state: attitude entry (1,1), body-to-world rotation" causality="local" variability="continuous" initial="calculated"> <!-- index 60 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="state.R[1,2]" valueReference="1301" description="state: attitude entry (1,2), body-to-world rotation" causality="local" variability="continuous" initial="calculated"> <!-- index 61 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="state.R[1,3]" valueReference="1302" description="state: attitude entry (1,3), body-to-world rotation" causality="local" variability="continuous" initial="calculated"> <!-- index 62 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="state.R[2,1]" valueReference="1303" description="state: attitude entry (2,1), body-to-world rotation" causality="local" variability="continuous" initial="calculated"> <!-- index 63 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="state.R[2,2]" valueReference="1304" description="state: attitude entry (2,2), body-to-world rotation" causality="local" variability="continuous" initial="calculated"> <!-- index 64 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="state.R[2,3]" valueReference="1305" description="state: attitude entry (2,3), body-to-world rotation" causality="local" variability="continuous" initial="calculated"> <!-- index 65 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="state.R[3,1]" valueReference="1306" description="state: attitude entry (3,1), body-to-world rotation" causality="local" variability="continuous" initial="calculated"> <!-- index 66 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="state.R[3,2]" valueReference="1307" description="state: attitude entry (3,2), body-to-world rotation" causality="local" variability="continuous" initial="calculated"> <!-- index 67 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="state.R[3,3]" valueReference="1308" description="state: attitude entry (3,3), body-to-world rotation" causality="local" variability="continuous" initial="calculated"> <!-- index 68 -->
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="state.o[1]" valueReference="1309" description="state: position, world frame, x component" causality="local" variability="continuous" initial="calculated"> <!-- index 69 -->
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="state.o[2]" valueReference="1310" description="state: position, world frame, y component" causality="local" variability="continuous" initial="calculated"> <!-- index 70 -->
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="state.o[3]" valueReference="1311" description="state: position, world frame, z component" causality="local" variability="continuous" initial="calculated"> <!-- index 71 -->
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="state.V[1]" valueReference="1312" description="state: velocity, body frame, axis 1" causality="local" variability="continuous" initial="calculated"> <!-- index 72 -->
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="state.V[2]" valueReference="1313" description="state: velocity, body frame, axis 2" causality="local" variability="continuous" initial="calculated"> <!-- index 73 -->
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="state.V[3]" valueReference="1314" description="state: velocity, body frame, axis 3" causality="local" variability="continuous" initial="calculated"> <!-- index 74 -->
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="state.Omega[1]" valueReference="1315" description="state: angular velocity, body frame, axis 1" causality="local" variability="continuous" initial="calculated"> <!-- index 75 -->
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="state.Omega[2]" valueReference="1316" description="state: angular velocity, body frame, axis 2" causality="local" variability="continuous" initial="calculated"> <!-- index 76 -->
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="state.Omega[3]" valueReference="1317" description="state: angular velocity, body frame, axis 3" causality="local" variability="continuous" initial="calculated"> <!-- index 77 -->
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- state derivatives (1400-1417) -->
    <ScalarVariable name="der(state.R[1,1])" valueReference="1400" description="time derivative of state.R[1,1]" causality="local" variability="continuous" initial="calculated"> <!-- index 78 -->
      <Real unit="1/s" derivative="60"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.R[1,2])" valueReference="1401" description="time derivative of state.R[1,2]" causality="local" variability="continuous" initial="calculated"> <!-- index 79 -->
      <Real unit="1/s" derivative="61"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.R[1,3])" valueReference="1402" description="time derivative of state.R[1,3]" causality="local" variability="continuous" initial="calculated"> <!-- index 80 -->
      <Real unit="1/s" derivative="62"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.R[2,1])" valueReference="1403" description="time derivative of state.R[2,1]" causality="local" variability="continuous" initial="calculated"> <!-- index 81 -->
      <Real unit="1/s" derivative="63"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.R[2,2])" valueReference="1404" description="time derivative of state.R[2,2]" causality="local" variability="continuous" initial="calculated"> <!-- index 82 -->
      <Real unit="1/s" derivative="64"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.R[2,3])" valueReference="1405" description="time derivative of state.R[2,3]" causality="local" variability="continuous" initial="calculated"> <!-- index 83 -->
      <Real unit="1/s" derivative="65"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.R[3,1])" valueReference="1406" description="time derivative of state.R[3,1]" causality="local" variability="continuous" initial="calculated"> <!-- index 84 -->
      <Real unit="1/s" derivative="66"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.R[3,2])" valueReference="1407" description="time derivative of state.R[3,2]" causality="local" variability="continuous" initial="calculated"> <!-- index 85 -->
      <Real unit="1/s" derivative="67"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.R[3,3])" valueReference="1408" description="time derivative of state.R[3,3]" causality="local" variability="continuous" initial="calculated"> <!-- index 86 -->
      <Real unit="1/s" derivative="68"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.o[1])" valueReference="1409" description="time derivative of state.o[1]" causality="local" variability="continuous" initial="calculated"> <!-- index 87 -->
      <Real unit="m/s" derivative="69"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.o[2])" valueReference="1410" description="time derivative of state.o[2]" causality="local" variability="continuous" initial="calculated"> <!-- index 88 -->
      <Real unit="m/s" derivative="70"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.o[3])" valueReference="1411" description="time derivative of state.o[3]" causality="local" variability="continuous" initial="calculated"> <!-- index 89 -->
      <Real unit="m/s" derivative="71"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.V[1])" valueReference="1412" description="time derivative of state.V[1]" causality="local" variability="continuous" initial="calculated"> <!-- index 90 -->
      <Real unit="m/s2" derivative="72"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.V[2])" valueReference="1413" description="time derivative of state.V[2]" causality="local" variability="continuous" initial="calculated"> <!-- index 91 -->
      <Real unit="m/s2" derivative="73"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.V[3])" valueReference="1414" description="time derivative of state.V[3]" causality="local" variability="continuous" initial="calculated"> <!-- index 92 -->
      <Real unit="m/s2" derivative="74"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.Omega[1])" valueReference="1415" description="time derivative of state.Omega[1]" causality="local" variability="continuous" initial="calculated"> <!-- index 93 -->
      <Real unit="rad/s2" derivative="75"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.Omega[2])" valueReference="1416" description="time derivative of state.Omega[2]" causality="local" variability="continuous" initial="calculated"> <!-- index 94 -->
      <Real unit="rad/s2" derivative="76"/>
    </ScalarVariable>
    <ScalarVariable name="der(state.Omega[3])" valueReference="1417" description="time derivative of state.Omega[3]" causality="local" variability="continuous" initial="calculated"> <!-- index 95 -->
      <Real unit="rad/s2" derivative="77"/>
    </ScalarVariable>
    <!-- actuator limits (appended: the indices above are unchanged) -->
    <ScalarVariable name="thrust_applied" valueReference="1022" description="thrust acting on the body: the command, clipped to [thrust_min, thrust_max] if limits" causality="output" variability="continuous" initial="calculated"> <!-- index 96 -->
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="torque_applied_body[1]" valueReference="1023" description="torque acting on the body about axis 1, body frame: the command, clipped to +-torque_max[1] if limits" causality="output" variability="continuous" initial="calculated"> <!-- index 97 -->
      <Real unit="N.m"/>
    </ScalarVariable>
    <ScalarVariable name="torque_applied_body[2]" valueReference="1024" description="torque acting on the body about axis 2, body frame: the command, clipped to +-torque_max[2] if limits" causality="output" variability="continuous" initial="calculated"> <!-- index 98 -->
      <Real unit="N.m"/>
    </ScalarVariable>
    <ScalarVariable name="torque_applied_body[3]" valueReference="1025" description="torque acting on the body about axis 3, body frame: the command, clipped to +-torque_max[3] if limits" causality="output" variability="continuous" initial="calculated"> <!-- index 99 -->
      <Real unit="N.m"/>
    </ScalarVariable>
    <ScalarVariable name="thrust_min" valueReference="1227" description="lower thrust limit (used if limits)" causality="parameter" variability="fixed" initial="exact"> <!-- index 100 -->
      <Real start="0.0" unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="thrust_max" valueReference="1228" description="upper thrust limit (used if limits); must be &gt; thrust_min" causality="parameter" variability="fixed" initial="exact"> <!-- index 101 -->
      <Real start="2.0" unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="torque_max[1]" valueReference="1229" description="limit of |torque| about axis 1, body frame (used if limits); must be &gt; 0" causality="parameter" variability="fixed" initial="exact"> <!-- index 102 -->
      <Real start="1.0" unit="N.m"/>
    </ScalarVariable>
    <ScalarVariable name="torque_max[2]" valueReference="1230" description="limit of |torque| about axis 2, body frame (used if limits); must be &gt; 0" causality="parameter" variability="fixed" initial="exact"> <!-- index 103 -->
      <Real start="1.0" unit="N.m"/>
    </ScalarVariable>
    <ScalarVariable name="torque_max[3]" valueReference="1231" description="limit of |torque| about axis 3, body frame (used if limits); must be &gt; 0" causality="parameter" variability="fixed" initial="exact"> <!-- index 104 -->
      <Real start="1.0" unit="N.m"/>
    </ScalarVariable>
    <ScalarVariable name="limits" valueReference="1500" description="if true, the actuators saturate (thrust and each torque component clipped to their limits)" causality="parameter" variability="fixed" initial="exact"> <!-- index 105 -->
      <Boolean start="false"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies="69"/>
      <Unknown index="2" dependencies="70"/>
      <Unknown index="3" dependencies="71"/>
      <Unknown index="4" dependencies="60"/>
      <Unknown index="5" dependencies="61"/>
      <Unknown index="6" dependencies="62"/>
      <Unknown index="7" dependencies="63"/>
      <Unknown index="8" dependencies="64"/>
      <Unknown index="9" dependencies="65"/>
      <Unknown index="10" dependencies="66"/>
      <Unknown index="11" dependencies="67"/>
      <Unknown index="12" dependencies="68"/>
      <Unknown index="13" dependencies="60 61 62 72 73 74"/>
      <Unknown index="14" dependencies="63 64 65 72 73 74"/>
      <Unknown index="15" dependencies="66 67 68 72 73 74"/>
      <Unknown index="16" dependencies="72"/>
      <Unknown index="17" dependencies="73"/>
      <Unknown index="18" dependencies="74"/>
      <Unknown index="19" dependencies="75"/>
      <Unknown index="20" dependencies="76"/>
      <Unknown index="21" dependencies="77"/>
      <Unknown index="22" dependencies="60 61 62 63 64 65 66 67 68"/>
      <Unknown index="96" dependencies="23"/>
      <Unknown index="97" dependencies="24"/>
      <Unknown index="98" dependencies="25"/>
      <Unknown index="99" dependencies="26"/>
    </Outputs>
    <Derivatives>
      <Unknown index="78" dependencies="61 62 76 77"/>
      <Unknown index="79" dependencies="60 62 75 77"/>
      <Unknown index="80" dependencies="60 61 75 76"/>
      <Unknown index="81" dependencies="64 65 76 77"/>
      <Unknown index="82" dependencies="63 65 75 77"/>
      <Unknown index="83" dependencies="63 64 75 76"/>
      <Unknown index="84" dependencies="67 68 76 77"/>
      <Unknown index="85" dependencies="66 68 75 77"/>
      <Unknown index="86" dependencies="66 67 75 76"/>
      <Unknown index="87" dependencies="60 61 62 72 73 74"/>
      <Unknown index="88" dependencies="63 64 65 72 73 74"/>
      <Unknown index="89" dependencies="66 67 68 72 73 74"/>
      <Unknown index="90" dependencies="27 28 29 60 63 66 73 74 76 77"/>
      <Unknown index="91" dependencies="27 28 29 61 64 67 72 74 75 77"/>
      <Unknown index="92" dependencies="23 27 28 29 62 65 68 72 73 75 76"/>
      <Unknown index="93" dependencies="24 25 26 30 75 76 77"/>
      <Unknown index="94" dependencies="24 25 26 31 75 76 77"/>
      <Unknown index="95" dependencies="24 25 26 32 75 76 77"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="1" dependencies="51"/>
      <Unknown index="2" dependencies="52"/>
      <Unknown index="3" dependencies="53"/>
      <Unknown index="4" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="5" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="6" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="7" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="8" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="9" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="10" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="11" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="12" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="13" dependencies="42 43 44 45 46 47 48 49 50 54 55 56"/>
      <Unknown index="14" dependencies="42 43 44 45 46 47 48 49 50 54 55 56"/>
      <Unknown index="15" dependencies="42 43 44 45 46 47 48 49 50 54 55 56"/>
      <Unknown index="16" dependencies="54"/>
      <Unknown index="17" dependencies="55"/>
      <Unknown index="18" dependencies="56"/>
      <Unknown index="19" dependencies="57"/>
      <Unknown index="20" dependencies="58"/>
      <Unknown index="21" dependencies="59"/>
      <Unknown index="22" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="60" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="61" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="62" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="63" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="64" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="65" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="66" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="67" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="68" dependencies="42 43 44 45 46 47 48 49 50"/>
      <Unknown index="69" dependencies="51"/>
      <Unknown index="70" dependencies="52"/>
      <Unknown index="71" dependencies="53"/>
      <Unknown index="72" dependencies="54"/>
      <Unknown index="73" dependencies="55"/>
      <Unknown index="74" dependencies="56"/>
      <Unknown index="75" dependencies="57"/>
      <Unknown index="76" dependencies="58"/>
      <Unknown index="77" dependencies="59"/>
      <Unknown index="78" dependencies="42 43 44 45 46 47 48 49 50 58 59"/>
      <Unknown index="79" dependencies="42 43 44 45 46 47 48 49 50 57 59"/>
      <Unknown index="80" dependencies="42 43 44 45 46 47 48 49 50 57 58"/>
      <Unknown index="81" dependencies="42 43 44 45 46 47 48 49 50 58 59"/>
      <Unknown index="82" dependencies="42 43 44 45 46 47 48 49 50 57 59"/>
      <Unknown index="83" dependencies="42 43 44 45 46 47 48 49 50 57 58"/>
      <Unknown index="84" dependencies="42 43 44 45 46 47 48 49 50 58 59"/>
      <Unknown index="85" dependencies="42 43 44 45 46 47 48 49 50 57 59"/>
      <Unknown index="86" dependencies="42 43 44 45 46 47 48 49 50 57 58"/>
      <Unknown index="87" dependencies="42 43 44 45 46 47 48 49 50 54 55 56"/>
      <Unknown index="88" dependencies="42 43 44 45 46 47 48 49 50 54 55 56"/>
      <Unknown index="89" dependencies="42 43 44 45 46 47 48 49 50 54 55 56"/>
      <Unknown index="90" dependencies="27 28 29 34 42 43 44 45 46 47 48 49 50 55 56 58 59"/>
      <Unknown index="91" dependencies="27 28 29 34 42 43 44 45 46 47 48 49 50 54 56 57 59"/>
      <Unknown index="92" dependencies="23 27 28 29 33 34 42 43 44 45 46 47 48 49 50 54 55 57 58 100 101 105"/>
      <Unknown index="93" dependencies="24 25 26 30 35 36 37 38 39 40 57 58 59 102 103 104 105"/>
      <Unknown index="94" dependencies="24 25 26 31 35 36 37 38 39 40 57 58 59 102 103 104 105"/>
      <Unknown index="95" dependencies="24 25 26 32 35 36 37 38 39 40 57 58 59 102 103 104 105"/>
      <Unknown index="96" dependencies="23 100 101 105"/>
      <Unknown index="97" dependencies="24 102 105"/>
      <Unknown index="98" dependencies="25 103 105"/>
      <Unknown index="99" dependencies="26 104 105"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
