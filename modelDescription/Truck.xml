<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Truck" guid="{6682e977-877c-5f46-8caa-3b4a57b21269}" description="Longitudinal heavy truck on a road profile (thesis eq. 3.11, RK4), self-driven by CC+DHSC or LACC, or driven by torque and brake inputs" author="leadpredict contributors" version="0.1.0" license="MIT OR Apache-2.0" generationTool="leadpredict-fmu 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Truck" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="1"><BaseUnit/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="g"><BaseUnit kg="1" factor="0.001"/></Unit>
    <Unit name="g/s"><BaseUnit kg="1" s="-1" factor="0.001"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="m2"><BaseUnit m="2"/></Unit>
    <Unit name="rpm"><BaseUnit s="-1" rad="1" factor="0.10471975511965977"/></Unit>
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
    <ScalarVariable name="truck_preset" valueReference="0" description="Truck preset: vecto40t (VECTO generic 40 t, 12-speed AMT) or thesis (thesis Table 3.2, one gear)" causality="parameter" variability="fixed" initial="exact">
      <String start="vecto40t"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="mass" valueReference="1" description="Vehicle mass (replaces the preset&apos;s)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" min="1000.0" max="100000.0" start="40000.0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="cd_a" valueReference="2" description="Drag area c_d A (replaces the preset&apos;s)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m2" min="1.0" max="15.0" start="5.6"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="past_road_end" valueReference="12" description="What happens when the truck passes the end of the road profile: 0 (default) the last grade is held and the step returns fmi2Warning once, with a message; 1 the step returns fmi2Error (the simulation should have ended at the road&apos;s end); 2 the profile is driven again from its start, copies laid end to end up to 2000 km (elevation continuing), then as 0" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="2" start="0"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="mu" valueReference="11" description="Tyre-road friction: braking (retarder and service brake) is capped at mu m g" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" min="0.1" max="1.2" start="0.8"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="controller" valueReference="3" description="Who drives: inputs (a follower plant: engine_torque_cmd and brake_force_cmd drive it), or the truck&apos;s own cruise control, cc (CC with downhill speed control) or lacc (look-ahead CC), for a leader" causality="parameter" variability="fixed" initial="exact">
      <String start="inputs"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="v_cc" valueReference="4" description="Cruise set speed v_CC (cc, lacc)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" min="2.7777777777777777" max="36.11111111111111" start="22.22222222222222"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="v_dhsc" valueReference="5" description="Downhill speed control limit v_DHSC, at least v_cc (cc, lacc)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" min="2.7777777777777777" max="36.11111111111111" start="23.333333333333332"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="s0" valueReference="6" description="Initial position along the road" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="-10000000.0" max="10000000.0" start="0.0"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="v0" valueReference="7" description="Initial speed" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" min="0.0" max="36.11111111111111" start="22.22222222222222"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="road_file" valueReference="8" description="Road profile CSV (columns s_m, grade): a file name inside the FMU&apos;s resources/ directory, or an absolute path or file:// URI of the user&apos;s own road; ignored when road_grade_table is set" causality="parameter" variability="fixed" initial="exact">
      <String start="vecto301_long_haul_10m.csv"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="road_grade_table" valueReference="10" description="The road as a parameter instead of road_file: entries s_m,grade separated by semicolons, positions increasing [m], grades as fractions (rise/run), e.g. &quot;0,0;1000,0.02;1500,-0.01&quot; (grade 0 from 0 m, 2 % uphill from 1000 m, 1 % downhill from 1500 m; the last grade holds to the end)" causality="parameter" variability="fixed" initial="exact">
      <String start=""/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="max_step" valueReference="9" description="Longest internal step: a communication step is split into equal RK4 steps no longer than this; the cruise controller runs at every internal step" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.001" max="10.0" start="0.1"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="engine_torque_cmd" valueReference="100" description="Requested engine torque when controller = inputs (clipped to [drag torque, full load]; below the drag torque the truck coasts with fuel cut-off)" causality="input" variability="continuous">
      <Real unit="N.m" min="-10000.0" max="10000.0" start="0.0"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="brake_force_cmd" valueReference="101" description="Requested brake force at the wheels when controller = inputs (retarder first, then service brake)" causality="input" variability="continuous">
      <Real unit="N" min="0.0" max="1000000.0" start="0.0"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="gap_ahead" valueReference="102" description="Bumper-to-bumper gap to the vehicle ahead, for drafting (the drag falls with the gap, leadpredict::vehicle::drafting); negative (default -1) = no vehicle ahead, constant drag" causality="input" variability="continuous">
      <Real unit="m" min="-1000000.0" max="1000000.0" start="-1.0"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="gap_behind" valueReference="103" description="Bumper-to-bumper gap to the vehicle behind (a close follower cuts this truck&apos;s drag a little); negative (default -1) = no vehicle behind" causality="input" variability="continuous">
      <Real unit="m" min="-1000000.0" max="1000000.0" start="-1.0"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="v" valueReference="200" description="Speed" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="s" valueReference="201" description="Position along the road" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="grade" valueReference="202" description="Road grade (rise/run) at the truck&apos;s position" causality="output" variability="continuous" initial="calculated">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="elevation" valueReference="203" description="Road elevation at the truck&apos;s position" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="gear" valueReference="204" description="Engaged gear, 1 = lowest" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="fuel_rate" valueReference="205" description="Mean fuel flow over the last step" causality="output" variability="continuous" initial="calculated">
      <Real unit="g/s"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="fuel_used" valueReference="206" description="Fuel used since initialization" causality="output" variability="continuous" initial="calculated">
      <Real unit="g"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="accel" valueReference="207" description="Mean acceleration over the last internal step" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="engine_torque" valueReference="208" description="Engine torque applied at the end of the last step" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="traction_force" valueReference="209" description="Engine force at the wheels (negative: engine drag)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="brake_force" valueReference="210" description="Retarder plus service brake force at the end of the last step" causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="engine_speed" valueReference="211" description="Engine speed" causality="output" variability="continuous" initial="calculated">
      <Real unit="rpm"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="18"/>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
      <Unknown index="24"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="18"/>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
      <Unknown index="24"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
