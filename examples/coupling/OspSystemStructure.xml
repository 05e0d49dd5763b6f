<?xml version="1.0" encoding="utf-8" ?>
<!-- Ship-motion FMU + TowedSystem FMU for libcosim (OSP), two-way coupling.
     Paths are relative to this file: build the ship FMU first with
       python examples/coupling/build_ship.py      (writes ship/build/ShipMotion.fmu)
     and the towed system with a release cargo build (writes fmu/TowedSystem.fmu); both write
     their OSP-IS model descriptions (<modelName>_OspModelDescription.xml) beside the FMU.
     For the one-way coupling set ship twoWay=false and keep the connection: the ship then
     ignores the force it receives (run_libcosim.py sets twoWay from its two_way argument). -->
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
    <StartTime>0.0</StartTime>
    <BaseStepSize>0.05</BaseStepSize>
    <Algorithm>fixedStep</Algorithm>
    <Simulators>
        <Simulator name="ship" source="ship/build/ShipMotion.fmu">
            <InitialValues>
                <InitialValue variable="twoWay">
                    <Boolean value="true"/>
                </InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="tow" source="../../fmu/TowedSystem.fmu"/>
    </Simulators>
    <Connections>
        <!-- The two tow-point ports, by their OSP-IS LinearMechanicalPort groups `towPoint`:
             ShipMotion_OspModelDescription.xml (beside ship/build/ShipMotion.fmu, written by
             build_ship.py) and TowedSystem_OspModelDescription.xml (beside fmu/TowedSystem.fmu,
             written by build.rs). libcosim pairs the ports' nested groups in order (Force with
             Force, LinearVelocity with LinearVelocity) and connects each output to its input:
             equivalent to the six VariableConnections
               tow.towPoint.force.{x,y,z}     -> ship.towForce.{x,y,z}
               ship.towPoint.velocity.{x,y,z} -> tow.towPoint.velocity.{x,y,z} -->
        <VariableGroupConnection>
            <VariableGroup simulator="ship" name="towPoint"/>
            <VariableGroup simulator="tow" name="towPoint"/>
        </VariableGroupConnection>
    </Connections>
</OspSystemStructure>
