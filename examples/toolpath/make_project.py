"""Generate the bundled toolpath project (examples/toolpath/toolpath.aml) around contour_pocket.cl.

contour_pocket.cl is hand-written APT CL data (mm): an 80 x 60 mm contour with 10 mm corner radii (CIRCLE
arcs) and a zig-zag pocket inside it, two operations joined by a RAPID link, 1 mm deep with an 8 mm end mill
pointing down, its origin at the centre of the part's top face. This writes the CAEX 3.0 project that mills it
with the bundled KUKA KR 270 R2700 ultra:

    python examples/toolpath/make_project.py

* Product: the toolpath as an ExternalDataReference (MIMEType text/x-apt, LengthUnit mm) and its placement,
  the AML Frame ``x, y, z`` (mm), ``rx, ry, rz`` (deg, R = Rz(rz) Ry(ry) Rx(rx); KUKA A, B, C = rz, ry, rx):
  the top face 100 mm above the robot's base plane, 1.3 m in front of it, turned 90 deg about z -- where the
  paper's square is milled (examples/square).
* Process: what a CL file does not state -- depth and width of cut, teeth, the material -- and the spindle
  speed (the CL's SPINDL says the same); the feed (FEDRAT) and the cutter (TLDATA) come from the toolpath.
* Resource: the bundled robot by name (BundledRobot, Tool), no robot data copied.
"""
from __future__ import annotations

import uuid
from pathlib import Path

HERE = Path(__file__).resolve().parent
TOOLPATH = "contour_pocket.cl"
PART_FRAME = {"x": 1300.0, "y": 0.0, "z": 100.0, "rx": 0.0, "ry": 0.0, "rz": 90.0}  # mm, deg
PROCESS = (("SpindleSpeed", "1/min", 1000), ("DepthOfCut", "mm", 1), ("WidthOfCut", "mm", 4), ("NrToolTeeth", None, 4))
MATERIAL = "S235JR"
ROBOT, TOOL = "kuka_kr270_r2700_ultra", "spindle_across_a6"

ROLES = "AutomationMLBaseRoleClassLib/AutomationMLBaseRole"
PPR = "AutomationMLInterfaceClassLib/AutomationMLBaseInterface/PPRConnector"
DATA = "AutomationMLInterfaceClassLib/AutomationMLBaseInterface/ExternalDataConnector/ExternalDataReference"


def _id(name: str) -> str:
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"stiffmill:examples/toolpath/{name}"))


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(float(x))


def _attr(name: str, value, unit: str | None = None, dtype: str = "xs:double", indent: int = 8) -> str:
    u = f' Unit="{unit}"' if unit else ""
    text = _num(value) if dtype == "xs:double" else value
    return f'{" " * indent}<Attribute Name="{name}"{u} AttributeDataType="{dtype}"><Value>{text}</Value></Attribute>'


def _link(name: str, a: str, b: str) -> str:
    return f'      <InternalLink Name="{name}" RefPartnerSideA="{_id(a)}" RefPartnerSideB="{_id(b)}"/>'


def document() -> str:
    """The text of toolpath.aml."""
    frame = [_attr(k, v, "mm" if k in "xyz" else "deg", indent=10) for k, v in PART_FRAME.items()]
    process = [_attr(n, v, u) for n, u, v in PROCESS]
    lines = [
        "<?xml version='1.0' encoding='UTF-8'?>",
        '<CAEXFile xmlns="http://www.dke.de/CAEX" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
        'SchemaVersion="3.0" FileName="toolpath.aml" '
        'xsi:schemaLocation="http://www.dke.de/CAEX CAEX_ClassModel_V.3.0.xsd">',
        "  <SuperiorStandardVersion>AutomationML 2.10</SuperiorStandardVersion>",
        '  <SourceDocumentInformation OriginName="stiffmill examples/toolpath/make_project.py" OriginID="stiffmill" '
        'OriginVersion="0.1.0" LastWritingDateTime="2026-01-01T00:00:00+00:00" OriginVendor="stiffmill" '
        'OriginProjectTitle="Contour and pocket from APT CL data"/>',
        '  <InstanceHierarchy Name="MillingCell">',
        f'    <InternalElement Name="MillingTask" ID="{_id("task")}">',
        "      <Description>Contour and pocket from APT CL data (examples/toolpath)</Description>",
        f'      <InternalElement Name="Part" ID="{_id("part")}">',
        '        <Attribute Name="Frame" RefAttributeType="AutomationMLBaseAttributeTypeLib/Frame">',
        *frame,
        "        </Attribute>",
        f'        <ExternalInterface Name="Toolpath" ID="{_id("part/Toolpath")}" RefBaseClassPath="{DATA}">',
        _attr("refURI", TOOLPATH, dtype="xs:anyURI", indent=10),
        _attr("MIMEType", "text/x-apt", dtype="xs:string", indent=10),
        _attr("LengthUnit", "mm", dtype="xs:string", indent=10),
        "        </ExternalInterface>",
        f'        <ExternalInterface Name="ProcessConnector" ID="{_id("part/PPR")}" RefBaseClassPath="{PPR}"/>',
        f'        <RoleRequirements RefBaseRoleClassPath="{ROLES}/Product"/>',
        "      </InternalElement>",
        f'      <InternalElement Name="Milling" ID="{_id("milling")}">',
        *process,
        _attr("Material", MATERIAL, dtype="xs:string"),
        f'        <ExternalInterface Name="ProductConnector" ID="{_id("milling/product")}" RefBaseClassPath="{PPR}"/>',
        f'        <ExternalInterface Name="ResourceConnector" ID="{_id("milling/resource")}" RefBaseClassPath="{PPR}"/>',
        f'        <RoleRequirements RefBaseRoleClassPath="{ROLES}/Process"/>',
        "      </InternalElement>",
        f'      <InternalElement Name="KUKA KR 270 R2700 ultra" ID="{_id("robot")}">',
        _attr("BundledRobot", ROBOT, dtype="xs:string"),
        _attr("Tool", TOOL, dtype="xs:string"),
        _attr("Configuration", 2),
        f'        <ExternalInterface Name="ProcessConnector" ID="{_id("robot/PPR")}" RefBaseClassPath="{PPR}"/>',
        '        <RoleRequirements RefBaseRoleClassPath="AutomationMLDMIRoleClassLib/DiscManufacturingEquipment/Robot"/>',
        "      </InternalElement>",
        _link("PartToMilling", "part/PPR", "milling/product"),
        _link("MillingToRobot", "milling/resource", "robot/PPR"),
        f'      <RoleRequirements RefBaseRoleClassPath="{ROLES}/Structure/ProcessStructure"/>',
        "    </InternalElement>",
        "  </InstanceHierarchy>",
        '  <InterfaceClassLib Name="AutomationMLInterfaceClassLib">',
        "    <Version>2.10.0</Version>",
        '    <InterfaceClass Name="AutomationMLBaseInterface">',
        '      <InterfaceClass Name="PPRConnector" RefBaseClassPath="AutomationMLBaseInterface"/>',
        '      <InterfaceClass Name="ExternalDataConnector" RefBaseClassPath="AutomationMLBaseInterface">',
        '        <Attribute Name="refURI" AttributeDataType="xs:anyURI"/>',
        '        <InterfaceClass Name="ExternalDataReference" RefBaseClassPath="ExternalDataConnector">',
        '          <Attribute Name="MIMEType" AttributeDataType="xs:string"/>',
        "        </InterfaceClass>",
        "      </InterfaceClass>",
        "    </InterfaceClass>",
        "  </InterfaceClassLib>",
        '  <RoleClassLib Name="AutomationMLBaseRoleClassLib">',
        "    <Version>2.10.0</Version>",
        '    <RoleClass Name="AutomationMLBaseRole">',
        *(f'      <RoleClass Name="{n}" RefBaseClassPath="AutomationMLBaseRole"/>' for n in ("Resource", "Product", "Process")),
        '      <RoleClass Name="Structure" RefBaseClassPath="AutomationMLBaseRole">',
        '        <RoleClass Name="ProcessStructure" RefBaseClassPath="Structure"/>',
        "      </RoleClass>",
        "    </RoleClass>",
        "  </RoleClassLib>",
        '  <RoleClassLib Name="AutomationMLDMIRoleClassLib">',
        "    <Version>2.10.0</Version>",
        f'    <RoleClass Name="DiscManufacturingEquipment" RefBaseClassPath="{ROLES}/Resource">',
        '      <RoleClass Name="Robot" RefBaseClassPath="DiscManufacturingEquipment"/>',
        "    </RoleClass>",
        "  </RoleClassLib>",
        "</CAEXFile>",
    ]
    return "\n".join(lines) + "\n"


def main() -> Path:
    out = HERE / "toolpath.aml"
    out.write_text(document(), encoding="utf-8")
    return out


if __name__ == "__main__":
    print(main())
