"""Copies of the built .ssp with members edited, dropped or added, for error-path tests."""
import zipfile


def edited_ssp(src, dst, edit=lambda name, data: data, extra_files=()):
    """Write dst from src; edit(name, data) returns the new bytes, or None to drop the member."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = edit(item.filename, zin.read(item.filename))
            if data is not None:
                zout.writestr(item, data)
        for name, data in extra_files:
            zout.writestr(name, data)
    return dst


def nest_in_subsystem(ssd: bytes, members, subsystem: str, factor: float = 1.0) -> bytes:
    """The .ssd with the components `members` moved into a subsystem of that name. Every
    connection that crosses its border is split at a connector of the subsystem (named
    '<component>_<connector>'); with `factor`, each inward crossing scales its signal by it and
    the inner half by 1/factor, so the flattened system is the same."""
    from lxml import etree
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    q = lambda tag: "{%s}%s" % (ns["ssd"], tag)
    root = etree.fromstring(ssd)
    system = root.find("ssd:System", ns)
    elements = system.find("ssd:Elements", ns)
    sub = etree.Element(q("System"), name=subsystem)
    connectors = etree.SubElement(sub, q("Connectors"))
    sub_elements = etree.SubElement(sub, q("Elements"))
    sub_connections = etree.SubElement(sub, q("Connections"))
    for comp in list(elements):
        if comp.get("name") in members:
            elements.remove(comp)
            sub_elements.append(comp)
    elements.append(sub)

    def scaled(conn, f):
        if f != 1.0:
            lt = etree.SubElement(conn, "{%s}LinearTransformation" % ns["ssc"])
            lt.set("factor", repr(f))
    made = set()
    for conn in list(system.find("ssd:Connections", ns)):
        a, b = conn.get("startElement"), conn.get("endElement")
        if a in members and b in members:                   # wholly inside
            conn.getparent().remove(conn)
            sub_connections.append(conn)
        elif a in members or b in members:                  # crosses the border
            inner, inner_conn = (a, conn.get("startConnector")) if a in members else (b, conn.get("endConnector"))
            name = f"{inner}_{inner_conn}"
            kind = "output" if a in members else "input"
            fresh = name not in made       # an output that leaves to several partners: one connector
            if fresh:
                made.add(name)
                c = etree.SubElement(connectors, q("Connector"), name=name, kind=kind)
                etree.SubElement(c, "{%s}Real" % ns["ssc"])
            if a in members:    # component -> subsystem connector; outside: subsystem -> the partner
                if fresh:
                    half = etree.SubElement(sub_connections, q("Connection"))
                    half.set("startElement", a); half.set("startConnector", inner_conn); half.set("endConnector", name)
                conn.set("startElement", subsystem); conn.set("startConnector", name)
            else:               # outside: partner -> subsystem connector (scaled); inside: on to the component
                half = etree.SubElement(sub_connections, q("Connection"))
                half.set("startConnector", name); half.set("endElement", b); half.set("endConnector", inner_conn)
                conn.set("endElement", subsystem); conn.set("endConnector", name)
                scaled(conn, factor)
                scaled(half, 1.0 / factor)
    # the schema wants Connectors, Elements, Connections in this order: the subsystem's are
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8")


def with_model_description(fmu_data: bytes, edit) -> bytes:
    """An FMU (its zip's bytes) whose modelDescription.xml is edit(text) -> text; the rest as it was."""
    import io
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(fmu_data)) as zin, zipfile.ZipFile(out, "w") as zout:
        for item in zin.infolist():
            member = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                member = edit(member.decode()).encode()
            zout.writestr(item, member)
    return out.getvalue()
