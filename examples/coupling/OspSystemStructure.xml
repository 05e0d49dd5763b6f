<?xml version="1.0" encoding="utf-8" ?>
<!-- Ship-motion FMU + TowedSystem FMU for libcosim (OSP), one-way coupling.
     Paths are relative to this file: build the ship FMU first with
       python examples/coupling/build_ship.py      (writes ship/build/ShipMotion.fmu)
     and the towed system with a release cargo build (writes fmu/TowedSystem.fmu); both write
     their OSP-IS model descriptions (<modelName>_OspModelDescription.xml) beside the FMU.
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
        <!-- The ship's tow-point velocity outputs to TowedSystem's velocity inputs, by their OSP-IS
             groups: ShipMotion_OspModelDescription.xml (beside ship/build/ShipMotion.fmu, written by
             build_ship.py) and TowedSystem_OspModelDescription.xml (beside fmu/TowedSystem.fmu,
             written by build.rs). Equivalent to three VariableConnections, x to x, y to y, z to z. -->
        <VariableGroupConnection>
            <VariableGroup simulator="ship" name="towPoint.velocity"/>
            <VariableGroup simulator="tow" name="towPoint.velocity"/>
        </VariableGroupConnection>
    </Connections>
</OspSystemStructure>
