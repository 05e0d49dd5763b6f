<?xml version="1.0" encoding="UTF-8"?>
<!-- The single source of truth for the FMU interface: build.rs reads this file, generates the
     Rust value-reference table from it, replaces @GUID@ by a hash of this text and packages it. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="TowedSystem"
  guid="@GUID@"
  description="A ship towing a submerged body on a long, flexible, inextensible cable (Schram and Reyle 1968), method of characteristics. Earth frame: X towing direction, Y up, Z lateral."
  author="towed_system contributors"
  version="0.1.0"
  license="MIT"
  generationTool="towed_system build.rs"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="TowedSystem"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="true"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="N">
      <BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="N/m">
      <BaseUnit kg="1" s="-2"/>
    </Unit>
    <Unit name="kg">
      <BaseUnit kg="1"/>
    </Unit>
    <Unit name="kg/m">
      <BaseUnit kg="1" m="-1"/>
    </Unit>
    <Unit name="kg/m3">
      <BaseUnit kg="1" m="-3"/>
    </Unit>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="m2">
      <BaseUnit m="2"/>
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors: refused calls, failed initialization"/>
    <Category name="logStatusWarning" description="Warnings and discarded steps (slack cable, ...)"/>
    <Category name="logAll" description="Everything, including one line per doStep (substeps, smallest tension)"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="60" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="towPoint.velocity.x" valueReference="1" causality="input" variability="continuous"
      description="Tow-point (ship) velocity, earth frame, X (towing direction) component">
      <Real unit="m/s" start="10.2889" min="-100" max="100"/>
    </ScalarVariable>
    <ScalarVariable name="towPoint.velocity.y" valueReference="2" causality="input" variability="continuous"
      description="Tow-point (ship) velocity, earth frame, Y (up) component">
      <Real unit="m/s" start="0" min="-100" max="100"/>
    </ScalarVariable>
    <ScalarVariable name="towPoint.velocity.z" valueReference="3" causality="input" variability="continuous"
      description="Tow-point (ship) velocity, earth frame, Z (lateral) component">
      <Real unit="m/s" start="0" min="-100" max="100"/>
    </ScalarVariable>
    <ScalarVariable name="towPoint.tension" valueReference="100" causality="output" variability="continuous" initial="calculated"
      description="Tension at the tow point T(L)">
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="towPoint.force.x" valueReference="101" causality="output" variability="continuous" initial="calculated"
      description="Force the towline exerts on the ship at the tow point, X (towing direction) component">
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="towPoint.force.y" valueReference="102" causality="output" variability="continuous" initial="calculated"
      description="Force the towline exerts on the ship at the tow point, Y (up) component">
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="towPoint.force.z" valueReference="103" causality="output" variability="continuous" initial="calculated"
      description="Force the towline exerts on the ship at the tow point, Z (lateral) component">
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="towPoint.position.x" valueReference="104" causality="output" variability="continuous" initial="calculated"
      description="Tow-point position, earth frame (starts at the origin), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="towPoint.position.y" valueReference="105" causality="output" variability="continuous" initial="calculated"
      description="Tow-point position, earth frame (starts at the origin), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="towPoint.position.z" valueReference="106" causality="output" variability="continuous" initial="calculated"
      description="Tow-point position, earth frame (starts at the origin), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="towPoint.elevationAngle" valueReference="107" causality="output" variability="continuous" initial="calculated"
      description="Angle phi of the cable tangent at the tow point above the horizontal, toward the ship">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="towPoint.lateralAngle" valueReference="108" causality="output" variability="continuous" initial="calculated"
      description="Out-of-plane angle theta of the cable tangent at the tow point">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="body.position.x" valueReference="109" causality="output" variability="continuous" initial="calculated"
      description="Towed-body position, earth frame (same origin as the tow point), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="body.position.y" valueReference="110" causality="output" variability="continuous" initial="calculated"
      description="Towed-body position, earth frame (same origin as the tow point), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="body.position.z" valueReference="111" causality="output" variability="continuous" initial="calculated"
      description="Towed-body position, earth frame (same origin as the tow point), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="body.velocity.x" valueReference="112" causality="output" variability="continuous" initial="calculated"
      description="Towed-body velocity, earth frame, X (towing direction) component">
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="body.velocity.y" valueReference="113" causality="output" variability="continuous" initial="calculated"
      description="Towed-body velocity, earth frame, Y (up) component">
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="body.velocity.z" valueReference="114" causality="output" variability="continuous" initial="calculated"
      description="Towed-body velocity, earth frame, Z (lateral) component">
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="body.depth" valueReference="115" causality="output" variability="continuous" initial="calculated"
      description="Depth of the body below the tow point (positive down)">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="body.layback" valueReference="116" causality="output" variability="continuous" initial="calculated"
      description="Horizontal distance from the tow point to the body">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="body.tension" valueReference="117" causality="output" variability="continuous" initial="calculated"
      description="Tension at the body T(0)">
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[0].x" valueReference="118" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 0/10 L from the body (0 = body, 10 = tow point), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[0].y" valueReference="119" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 0/10 L from the body (0 = body, 10 = tow point), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[0].z" valueReference="120" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 0/10 L from the body (0 = body, 10 = tow point), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[1].x" valueReference="121" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 1/10 L from the body (0 = body, 10 = tow point), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[1].y" valueReference="122" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 1/10 L from the body (0 = body, 10 = tow point), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[1].z" valueReference="123" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 1/10 L from the body (0 = body, 10 = tow point), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[2].x" valueReference="124" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 2/10 L from the body (0 = body, 10 = tow point), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[2].y" valueReference="125" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 2/10 L from the body (0 = body, 10 = tow point), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[2].z" valueReference="126" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 2/10 L from the body (0 = body, 10 = tow point), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[3].x" valueReference="127" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 3/10 L from the body (0 = body, 10 = tow point), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[3].y" valueReference="128" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 3/10 L from the body (0 = body, 10 = tow point), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[3].z" valueReference="129" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 3/10 L from the body (0 = body, 10 = tow point), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[4].x" valueReference="130" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 4/10 L from the body (0 = body, 10 = tow point), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[4].y" valueReference="131" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 4/10 L from the body (0 = body, 10 = tow point), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[4].z" valueReference="132" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 4/10 L from the body (0 = body, 10 = tow point), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[5].x" valueReference="133" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 5/10 L from the body (0 = body, 10 = tow point), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[5].y" valueReference="134" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 5/10 L from the body (0 = body, 10 = tow point), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[5].z" valueReference="135" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 5/10 L from the body (0 = body, 10 = tow point), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[6].x" valueReference="136" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 6/10 L from the body (0 = body, 10 = tow point), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[6].y" valueReference="137" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 6/10 L from the body (0 = body, 10 = tow point), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[6].z" valueReference="138" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 6/10 L from the body (0 = body, 10 = tow point), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[7].x" valueReference="139" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 7/10 L from the body (0 = body, 10 = tow point), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[7].y" valueReference="140" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 7/10 L from the body (0 = body, 10 = tow point), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[7].z" valueReference="141" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 7/10 L from the body (0 = body, 10 = tow point), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[8].x" valueReference="142" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 8/10 L from the body (0 = body, 10 = tow point), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[8].y" valueReference="143" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 8/10 L from the body (0 = body, 10 = tow point), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[8].z" valueReference="144" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 8/10 L from the body (0 = body, 10 = tow point), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[9].x" valueReference="145" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 9/10 L from the body (0 = body, 10 = tow point), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[9].y" valueReference="146" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 9/10 L from the body (0 = body, 10 = tow point), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[9].z" valueReference="147" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 9/10 L from the body (0 = body, 10 = tow point), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[10].x" valueReference="148" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 10/10 L from the body (0 = body, 10 = tow point), X (towing direction) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[10].y" valueReference="149" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 10/10 L from the body (0 = body, 10 = tow point), Y (up) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="cable.station[10].z" valueReference="150" causality="output" variability="continuous" initial="calculated"
      description="Cable point at arc length s = 10/10 L from the body (0 = body, 10 = tow point), Z (lateral) component">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="solver.substeps" valueReference="300" causality="output" variability="discrete" initial="calculated"
      description="Substeps taken by the characteristic stepper in the last doStep">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="cable.length" valueReference="500" causality="parameter" variability="fixed" initial="exact"
      description="Towline length L; allowed (0, 20000]">
      <Real unit="m" start="121.92" min="0" max="20000"/>
    </ScalarVariable>
    <ScalarVariable name="cable.segments" valueReference="501" causality="parameter" variability="fixed" initial="exact"
      description="Number of segments N of the arc-length mesh; allowed [2, 100000]">
      <Integer start="80" min="2" max="100000"/>
    </ScalarVariable>
    <ScalarVariable name="cable.massPerLength" valueReference="502" causality="parameter" variability="fixed" initial="exact"
      description="Towline mass per unit length; allowed (0, 1e4]">
      <Real unit="kg/m" start="4.241" min="0" max="1e4"/>
    </ScalarVariable>
    <ScalarVariable name="cable.weightPerLength" valueReference="503" causality="parameter" variability="fixed" initial="exact"
      description="Towline weight in water per unit length (acts along -Y); allowed [0, 1e5] and at most cable.massPerLength x g (buoyancy is not negative)">
      <Real unit="N/m" start="24.81" min="0" max="1e5"/>
    </ScalarVariable>
    <ScalarVariable name="cable.normalDragWidth" valueReference="504" causality="parameter" variability="fixed" initial="exact"
      description="Reference width of the normal drag (fairing chord or cable diameter); allowed [0, 1]">
      <Real unit="m" start="0.1143" min="0" max="1"/>
    </ScalarVariable>
    <ScalarVariable name="cable.normalDragCoefficient" valueReference="505" causality="parameter" variability="fixed" initial="exact"
      description="Normal (cross-flow) drag coefficient; allowed [0, 2]">
      <Real start="0.1" min="0" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="cable.normalLiftCoefficient" valueReference="506" causality="parameter" variability="fixed" initial="exact"
      description="Fairing lift coefficient; allowed [-0.5, 0.5]">
      <Real start="0" min="-0.5" max="0.5"/>
    </ScalarVariable>
    <ScalarVariable name="cable.tangentialDragPerimeter" valueReference="507" causality="parameter" variability="fixed" initial="exact"
      description="Wetted perimeter of the tangential friction; allowed [0, 10]">
      <Real unit="m" start="0.24" min="0" max="10"/>
    </ScalarVariable>
    <ScalarVariable name="cable.tangentialDragCoefficient" valueReference="508" causality="parameter" variability="fixed" initial="exact"
      description="Tangential friction coefficient; allowed [0, 1]">
      <Real start="0.003" min="0" max="1"/>
    </ScalarVariable>
    <ScalarVariable name="body.mass" valueReference="509" causality="parameter" variability="fixed" initial="exact"
      description="Towed-body mass; allowed (0, 1e5]">
      <Real unit="kg" start="4082" min="0" max="1e5"/>
    </ScalarVariable>
    <ScalarVariable name="body.addedMass" valueReference="510" causality="parameter" variability="fixed" initial="exact"
      description="Added mass of the body (isotropic); allowed [0, 1e5]">
      <Real unit="kg" start="0" min="0" max="1e5"/>
    </ScalarVariable>
    <ScalarVariable name="body.weightInWater" valueReference="511" causality="parameter" variability="fixed" initial="exact"
      description="Body weight in water (acts along -Y); allowed [0, 1e9] and at most body.mass x g (buoyancy is not negative)">
      <Real unit="N" start="35590" min="0" max="1e9"/>
    </ScalarVariable>
    <ScalarVariable name="body.referenceArea" valueReference="512" causality="parameter" variability="fixed" initial="exact"
      description="Reference area of body drag and lift; allowed [0, 1e4]">
      <Real unit="m2" start="3.716" min="0" max="1e4"/>
    </ScalarVariable>
    <ScalarVariable name="body.dragCoefficient" valueReference="513" causality="parameter" variability="fixed" initial="exact"
      description="Body drag coefficient; allowed [0, 100]">
      <Real start="0.044" min="0" max="100"/>
    </ScalarVariable>
    <ScalarVariable name="body.liftCoefficient" valueReference="514" causality="parameter" variability="fixed" initial="exact"
      description="Body depressing lift coefficient (force along -Y); allowed [0, 100]">
      <Real start="0" min="0" max="100"/>
    </ScalarVariable>
    <ScalarVariable name="water.density" valueReference="515" causality="parameter" variability="fixed" initial="exact"
      description="Water density; allowed (0, 1e4]">
      <Real unit="kg/m3" start="1025" min="0" max="1e4"/>
    </ScalarVariable>
    <ScalarVariable name="water.current.x" valueReference="516" causality="parameter" variability="fixed" initial="exact"
      description="Uniform current velocity, earth frame, X (towing direction) component; allowed [-50, 50]">
      <Real unit="m/s" start="0" min="-50" max="50"/>
    </ScalarVariable>
    <ScalarVariable name="water.current.y" valueReference="517" causality="parameter" variability="fixed" initial="exact"
      description="Uniform current velocity, earth frame, Y (up) component; allowed [-50, 50]">
      <Real unit="m/s" start="0" min="-50" max="50"/>
    </ScalarVariable>
    <ScalarVariable name="water.current.z" valueReference="518" causality="parameter" variability="fixed" initial="exact"
      description="Uniform current velocity, earth frame, Z (lateral) component; allowed [-50, 50]">
      <Real unit="m/s" start="0" min="-50" max="50"/>
    </ScalarVariable>
    <ScalarVariable name="solver.scheme" valueReference="519" causality="parameter" variability="fixed" initial="exact"
      description="Discretisation: 1 = Paper (first order, as published), 2 = SecondOrder (predictor-corrector, default)">
      <Integer start="2" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="solver.maxSubstep" valueReference="520" causality="parameter" variability="fixed" initial="exact"
      description="Largest substep of the characteristic stepper; allowed (0, 10]">
      <Real unit="s" start="0.02" min="0" max="10"/>
    </ScalarVariable>
    <ScalarVariable name="solver.courantNumber" valueReference="521" causality="parameter" variability="fixed" initial="exact"
      description="Courant number of the substep; allowed (0, 1]">
      <Real start="0.8" min="0" max="1"/>
    </ScalarVariable>
    <ScalarVariable name="solver.minTension" valueReference="522" causality="parameter" variability="fixed" initial="exact"
      description="Smallest tension allowed on the line (below it a step is refused as slack); allowed (0, 1e9]">
      <Real unit="N" start="1" min="0" max="1e9"/>
    </ScalarVariable>
    <ScalarVariable name="solver.tolerance" valueReference="523" causality="parameter" variability="fixed" initial="exact"
      description="Tolerance of the Newton solve per substep: the bound on its estimated remainder (K times the square of the last scaled correction); allowed [1e-12, 1e-4]">
      <Real start="1e-07" min="1e-12" max="0.0001"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="13" dependencies=""/>
      <Unknown index="14" dependencies=""/>
      <Unknown index="15" dependencies=""/>
      <Unknown index="16" dependencies=""/>
      <Unknown index="17" dependencies=""/>
      <Unknown index="18" dependencies=""/>
      <Unknown index="19" dependencies=""/>
      <Unknown index="20" dependencies=""/>
      <Unknown index="21" dependencies=""/>
      <Unknown index="22" dependencies=""/>
      <Unknown index="23" dependencies=""/>
      <Unknown index="24" dependencies=""/>
      <Unknown index="25" dependencies=""/>
      <Unknown index="26" dependencies=""/>
      <Unknown index="27" dependencies=""/>
      <Unknown index="28" dependencies=""/>
      <Unknown index="29" dependencies=""/>
      <Unknown index="30" dependencies=""/>
      <Unknown index="31" dependencies=""/>
      <Unknown index="32" dependencies=""/>
      <Unknown index="33" dependencies=""/>
      <Unknown index="34" dependencies=""/>
      <Unknown index="35" dependencies=""/>
      <Unknown index="36" dependencies=""/>
      <Unknown index="37" dependencies=""/>
      <Unknown index="38" dependencies=""/>
      <Unknown index="39" dependencies=""/>
      <Unknown index="40" dependencies=""/>
      <Unknown index="41" dependencies=""/>
      <Unknown index="42" dependencies=""/>
      <Unknown index="43" dependencies=""/>
      <Unknown index="44" dependencies=""/>
      <Unknown index="45" dependencies=""/>
      <Unknown index="46" dependencies=""/>
      <Unknown index="47" dependencies=""/>
      <Unknown index="48" dependencies=""/>
      <Unknown index="49" dependencies=""/>
      <Unknown index="50" dependencies=""/>
      <Unknown index="51" dependencies=""/>
      <Unknown index="52" dependencies=""/>
      <Unknown index="53" dependencies=""/>
      <Unknown index="54" dependencies=""/>
      <Unknown index="55" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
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
      <Unknown index="43"/>
      <Unknown index="44"/>
      <Unknown index="45"/>
      <Unknown index="46"/>
      <Unknown index="47"/>
      <Unknown index="48"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
      <Unknown index="55"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
