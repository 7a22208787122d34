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
    <route id="highway" edges="hw0 hw1 hw2 hw3 hw4 hw5 hw6 hw7 hw8 hw9 hw10 hw11 hw12 hw13 hw14 hw15 hw16 hw17 hw18 hw19 hw20 hw21"/>
    <vehicle id="p1_0" type="truck_lead_cc" route="highway" depart="0.0" departLane="0" departSpeed="22.2"/>
    <flow id="cars" type="car" route="highway" begin="0" end="5400" vehsPerHour="900" departLane="random" departSpeed="desired"/>
    <vehicle id="p1_1" type="truck_follower" route="highway" depart="2.2" departLane="0" departSpeed="22.2"/>
    <vehicle id="p1_2" type="truck_follower" route="highway" depart="4.4" departLane="0" departSpeed="22.2"/>
    <flow id="trucks" type="truck_sumo" route="highway" begin="30" end="5400" vehsPerHour="90" departLane="0" departSpeed="desired"/>
    <vehicle id="p2_0" type="truck_lead_lacc" route="highway" depart="60.0" departLane="0" departSpeed="22.2"/>
    <vehicle id="p2_1" type="truck_follower" route="highway" depart="62.2" departLane="0" departSpeed="22.2"/>
    <vehicle id="p2_2" type="truck_follower" route="highway" depart="64.4" departLane="0" departSpeed="22.2"/>
    <vehicle id="p2_3" type="truck_follower" route="highway" depart="66.6" departLane="0" departSpeed="22.2"/>
    <vehicle id="p3_0" type="truck_lead_cc" route="highway" depart="150.0" departLane="0" departSpeed="22.2"/>
    <vehicle id="p3_1" type="truck_follower" route="highway" depart="152.2" departLane="0" departSpeed="22.2"/>
    <vehicle id="p4_0" type="truck_lead_lacc" route="highway" depart="260.0" departLane="0" departSpeed="22.2"/>
    <vehicle id="p4_1" type="truck_follower" route="highway" depart="262.2" departLane="0" departSpeed="22.2"/>
    <vehicle id="p4_2" type="truck_follower" route="highway" depart="264.4" departLane="0" departSpeed="22.2"/>
    <vehicle id="p5_0" type="truck_lead_cc" route="highway" depart="380.0" departLane="0" departSpeed="22.2"/>
    <vehicle id="p5_1" type="truck_follower" route="highway" depart="382.2" departLane="0" departSpeed="22.2"/>
    <vehicle id="p5_2" type="truck_follower" route="highway" depart="384.4" departLane="0" departSpeed="22.2"/>
    <vehicle id="p5_3" type="truck_follower" route="highway" depart="386.6" departLane="0" departSpeed="22.2"/>
    <vehicle id="p6_0" type="truck_lead_lacc" route="highway" depart="500.0" departLane="0" departSpeed="22.2"/>
    <vehicle id="p6_1" type="truck_follower" route="highway" depart="502.2" departLane="0" departSpeed="22.2"/>
</routes>
