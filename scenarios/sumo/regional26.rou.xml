<routes>
    <!-- Trucks driven by leadpredict (speed pushed with setSpeed each step). Loose speed/accel/decel limits so that SUMO
         only intervenes through its safe-speed check; no speed-gain lane changes (they keep right). -->
    <vType id="truck_lead_cc" vClass="truck" length="16.5" minGap="2.5" maxSpeed="27.8" accel="2" decel="6"
           emergencyDecel="9" tau="0.5" speedFactor="1" lcSpeedGain="0" lcKeepRight="10"
           emissionClass="HBEFA4/TT_AT_gt34-40t_Euro-VI_D-E" mass="40000" color="0,0,1"/>
    <vType id="truck_lead_lacc" vClass="truck" length="16.5" minGap="2.5" maxSpeed="27.8" accel="2" decel="6"
           emergencyDecel="9" tau="0.5" speedFactor="1" lcSpeedGain="0" lcKeepRight="10"
           emissionClass="HBEFA4/TT_AT_gt34-40t_Euro-VI_D-E" mass="40000" color="0,0.6,1"/>
    <vType id="truck_follower" vClass="truck" length="16.5" minGap="2.5" maxSpeed="27.8" accel="2" decel="6"
           emergencyDecel="9" tau="0.5" speedFactor="1" lcSpeedGain="0" lcKeepRight="10"
           emissionClass="HBEFA4/TT_AT_gt34-40t_Euro-VI_D-E" mass="40000" color="1,0.5,0"/>
    <!-- Ordinary traffic with SUMO's own models. -->
    <vType id="truck_sumo" vClass="truck" length="16.5" maxSpeed="23.6" speedFactor="normc(1,0.03,0.9,1.05)"
           emissionClass="HBEFA4/TT_AT_gt34-40t_Euro-VI_D-E" mass="40000" color="0.5,0.5,0.5"/>
    <vType id="car" vClass="passenger" maxSpeed="36.1" speedFactor="normc(1,0.1,0.75,1.2)" color="1,1,0"/>
    <route id="highway" edges="hw0 hw1 hw2 hw3 hw4"/>
    <vehicle id="p1_0" type="truck_lead_cc" route="highway" depart="0.0" departLane="0" departSpeed="22.2"/>
    <flow id="cars" type="car" route="highway" begin="0" end="1800" vehsPerHour="900" departLane="random" departSpeed="desired"/>
    <vehicle id="p1_1" type="truck_follower" route="highway" depart="2.2" departLane="0" departSpeed="22.2"/>
    <vehicle id="p1_2" type="truck_follower" route="highway" depart="4.4" departLane="0" departSpeed="22.2"/>
    <flow id="trucks" type="truck_sumo" route="highway" begin="30" end="1800" vehsPerHour="90" departLane="0" departSpeed="desired"/>
    <vehicle id="p2_0" type="truck_lead_lacc" route="highway" depart="45.0" departLane="0" departSpeed="22.2"/>
    <vehicle id="p2_1" type="truck_follower" route="highway" depart="47.2" departLane="0" departSpeed="22.2"/>
    <vehicle id="p2_2" type="truck_follower" route="highway" depart="49.4" departLane="0" departSpeed="22.2"/>
    <vehicle id="p2_3" type="truck_follower" route="highway" depart="51.6" departLane="0" departSpeed="22.2"/>
    <vehicle id="p3_0" type="truck_lead_cc" route="highway" depart="90.0" departLane="0" departSpeed="22.2"/>
    <vehicle id="p3_1" type="truck_follower" route="highway" depart="92.2" departLane="0" departSpeed="22.2"/>
</routes>
