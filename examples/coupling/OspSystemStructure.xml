<?xml version="1.0" encoding="utf-8" ?>
<!-- Ship-motion FMU + TowedSystem FMU for libcosim (OSP), one-way coupling.
     Paths are relative to this file: build the ship FMU first with
       python examples/coupling/build_ship.py      (writes ship/build/ShipMotion.fmu)
     and the towed system with a release cargo build (writes fmu/TowedSystem.fmu).
     For the two-way coupling set ship twoWay=true and add the connection
       tow.towPoint.force.x -> ship.towForce.x  (run_libcosim.py does both with two_way=True). -->
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
    <StartTime>0.0</StartTime>
    <BaseStepSize>0.05</BaseStepSize>
    <Algorithm>fixedStep</Algorithm>
    <Simulators>
        <Simulator name="ship" source="ship/build/ShipMotion.fmu">
            <InitialValues>
                <InitialValue variable="twoWay">
                    <Boolean value="false"/>
                </InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="tow" source="../../fmu/TowedSystem.fmu"/>
    </Simulators>
    <Connections>
        <VariableConnection>
            <Variable simulator="ship" name="towPoint.velocity.x"/>
            <Variable simulator="tow" name="towPoint.velocity.x"/>
        </VariableConnection>
        <VariableConnection>
            <Variable simulator="ship" name="towPoint.velocity.y"/>
            <Variable simulator="tow" name="towPoint.velocity.y"/>
        </VariableConnection>
        <VariableConnection>
            <Variable simulator="ship" name="towPoint.velocity.z"/>
            <Variable simulator="tow" name="towPoint.velocity.z"/>
        </VariableConnection>
    </Connections>
</OspSystemStructure>
