<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="LeadFollower" guid="{702160d0-50c6-5c34-9078-9e19319fe9a3}" description="Fuel-saving follower of a preceding truck: leader speed predictor plus MPC (or constant-gap ACC), from own GPS and radar to engine torque and brake demand" author="leadpredict contributors" version="0.1.0" license="MIT OR Apache-2.0" generationTool="leadpredict-fmu 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="LeadFollower" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="1"><BaseUnit/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="m2"><BaseUnit m="2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Instantiation, initialization, reset and termination"/>
    <Category name="logStatusWarning" description="Warnings"/>
    <Category name="logStatusError" description="Refused calls and values, model errors"/>
    <Category name="logStatusFatal" description="Internal errors (panics)"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="600.0" stepSize="1.0"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="truck_preset" valueReference="0" description="Own truck preset: vecto40t or thesis" causality="parameter" variability="fixed" initial="exact">
      <String start="vecto40t"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="mass" valueReference="1" description="Own vehicle mass (replaces the preset&apos;s)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" min="1000.0" max="100000.0" start="40000.0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="cd_a" valueReference="2" description="Own drag area c_d A (replaces the preset&apos;s)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m2" min="1.0" max="15.0" start="5.6"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="mu" valueReference="15" description="Tyre-road friction: the MPC and its emergency law plan braking up to mu m g (set the plant Truck&apos;s mu alike)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" min="0.1" max="1.2" start="0.8"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="follower" valueReference="3" description="Controller: mpc (leader predictor + fuel-saving MPC) or acc (constant-gap ACC; the predictor then only feeds the prediction outputs)" causality="parameter" variability="fixed" initial="exact">
      <String start="mpc"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="predictor" valueReference="4" description="Leader predictor: auto (an online mix of the CC and LACC predictors, the learned map and constant speed, weighted by their recent errors on the road context ahead: level, climb or descent; it also names the leader&apos;s controller), pooled (auto with its errors pooled over the road contexts, the default before 2026-12-25), classifier (the CC or LACC predictor of the controller it names), ensemble, learned, switched_arx, switched_greybox, arx or constant (contextual is accepted as auto)" causality="parameter" variability="fixed" initial="exact">
      <String start="auto"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="until_trained" valueReference="17" description="What the predictor answers until it is trained: truck_prior (a truck made like this one, at v_set until 30 level-road speeds of the leader are seen, then at their median until they make a plateau and at the plateau after, under cruise control with downhill speed control or under look-ahead cruise control, whichever has predicted better; for auto and ensemble also a candidate of their mix) or constant (constant speed, the thesis&apos; fallback)" causality="parameter" variability="fixed" initial="exact">
      <String start="truck_prior"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="desired_gap" valueReference="5" description="Desired bumper-to-bumper gap" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="2.0" max="300.0" start="24.0"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="safe_gap" valueReference="6" description="Safe gap, below desired_gap: the MPC&apos;s minimum gap and the threshold of its emergency law (0: half the desired gap, as scenario files)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="0.0" max="300.0" start="0.0"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="horizon" valueReference="7" description="Prediction and MPC horizon" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="10.0" max="600.0" start="150.0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="v_set" valueReference="8" description="ACC speed without a radar target" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" min="2.7777777777777777" max="36.11111111111111" start="22.22222222222222"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="v_max" valueReference="9" description="MPC speed limit of the own truck" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" min="2.7777777777777777" max="36.11111111111111" start="25.0"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="leader_length" valueReference="10" description="Added to the radar gap to place the leader (0: positions are compared directly)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="0.0" max="30.0" start="0.0"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="road_file" valueReference="11" description="Road profile CSV (columns s_m, grade): a file name inside the FMU&apos;s resources/ directory, or an absolute path or file:// URI of the user&apos;s own road; ignored when road_grade_table is set" causality="parameter" variability="fixed" initial="exact">
      <String start="vecto301_long_haul_10m.csv"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="road_grade_table" valueReference="14" description="The road as a parameter instead of road_file: entries s_m,grade separated by semicolons, positions increasing [m], grades as fractions (rise/run), e.g. &quot;0,0;1000,0.02;1500,-0.01&quot; (grade 0 from 0 m, 2 % uphill from 1000 m, 1 % downhill from 1500 m; the last grade holds to the end)" causality="parameter" variability="fixed" initial="exact">
      <String start=""/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="past_road_end" valueReference="16" description="What happens when the truck passes the end of the road profile: 0 (default) the last grade is held and the step returns fmi2Warning once, with a message; 1 the step returns fmi2Error (the simulation should have ended at the road&apos;s end); 2 the profile is driven again from its start, copies laid end to end up to 2000 km (elevation continuing), then as 0" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="2" start="0"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="max_step" valueReference="12" description="Internal step of the own-truck model used for gear prediction; set it to the plant&apos;s max_step" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.001" max="10.0" start="0.1"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="v_own" valueReference="100" description="Own speed (GPS)" causality="input" variability="continuous">
      <Real unit="m/s" min="0.0" max="60.0" start="0.0"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="s_own" valueReference="101" description="Own position along the road (GPS)" causality="input" variability="continuous">
      <Real unit="m" min="-100000000.0" max="100000000.0" start="0.0"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="drafting" valueReference="13" description="1: the own-truck model and the MPC&apos;s prediction model have gap-dependent drag (leadpredict::vehicle::drafting) at the radar gap; feed the plant Truck&apos;s gap_ahead too. 0 (default): constant drag, the thesis&apos; model" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="1" start="0"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="radar_gap" valueReference="102" description="Radar gap to the leader (ignored without a target)" causality="input" variability="continuous">
      <Real unit="m" min="0.0" max="1000.0" start="24.0"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="radar_relative_speed" valueReference="103" description="Radar relative speed, leader minus own (ignored without a target)" causality="input" variability="continuous">
      <Real unit="m/s" min="-60.0" max="60.0" start="0.0"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="radar_target" valueReference="104" description="Radar target present" causality="input" variability="discrete">
      <Boolean start="true"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="engine_torque_cmd" valueReference="200" description="Engine torque command for the plant (Truck engine_torque_cmd); -10000 means coast with fuel cut-off" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="brake_force_cmd" valueReference="201" description="Brake force demand at the wheels for the plant (Truck brake_force_cmd)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="engine_torque" valueReference="202" description="The command clipped to the own truck&apos;s drag and full-load torque at the current speed" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="traction_force" valueReference="203" description="Engine force at the wheels of engine_torque (negative: engine drag)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="accel" valueReference="204" description="Mean acceleration the command gives over the step (own truck model)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="v_ref" valueReference="205" description="Reference speed at the end of the step: the MPC plan&apos;s speed (mpc), or the own truck model&apos;s speed under the command (acc)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="v_leader_pred_10" valueReference="206" description="Predicted leader speed 10 s after the last solve, as the MPC used it (capped at what a truck reaches at full traction)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="v_leader_pred_30" valueReference="207" description="Predicted leader speed 30 s after the last solve, as the MPC used it" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="v_leader_pred_60" valueReference="208" description="Predicted leader speed 60 s after the last solve, as the MPC used it" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="v_leader_pred_150" valueReference="209" description="Predicted leader speed 150 s after the last solve, as the MPC used it (the end of the horizon if shorter)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="prediction_valid" valueReference="210" description="A leader prediction exists (the v_leader_pred outputs are 0 otherwise)" causality="output" variability="discrete" initial="calculated">
      <Boolean/>
    </ScalarVariable>
    <!-- index 35 -->
    <ScalarVariable name="predictor_trained" valueReference="211" description="The predictor has learned enough to be trusted (else it predicts constant speed)" causality="output" variability="discrete" initial="calculated">
      <Boolean/>
    </ScalarVariable>
    <!-- index 36 -->
    <ScalarVariable name="v_cc_est" valueReference="212" description="Estimated leader cruise set speed (0: no estimate)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 37 -->
    <ScalarVariable name="v_dhsc_est" valueReference="213" description="Estimated leader downhill speed limit (0: no estimate)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 38 -->
    <ScalarVariable name="believed_controller" valueReference="214" description="Leader controller the classifier believes in: 0 unknown, 1 CC, 2 LACC" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <!-- index 39 -->
    <ScalarVariable name="mpc_status" valueReference="215" description="Last QP: -1 none (acc or no solve yet), 0 solved, 1 almost solved, 2 infeasible, 3 iteration limit, 4 numerical error, 5 bad input, 6 solver failure" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <!-- index 40 -->
    <ScalarVariable name="fallback" valueReference="216" description="Safety law in charge: 0 none (plan drives), 1 gap below safe, 2 QP failed, 3 target lost, 4 no prediction" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <!-- index 41 -->
    <ScalarVariable name="solve_time" valueReference="217" description="Wall time of the controller in the last step (QP solve for mpc)" causality="output" variability="continuous" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 42 -->
    <ScalarVariable name="gear" valueReference="218" description="Gear of the own truck model, 1 = lowest" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="24"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="24"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
