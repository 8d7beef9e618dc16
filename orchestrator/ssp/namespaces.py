"""The XML namespaces of SSP 1.0 and of the Open Simulation Platform annotations (the one place).

The project's reader matches elements by namespace URI, never by prefix; the writer uses the
prefixes ``ssd``/``ssc``/``ssv``/``osp`` because libcosim's parser matches those literally.
"""

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
"""prefix -> namespace URI (SSP 1.0 standard, section 2.2; OSP's SSP extension)."""

OSP_NS = NS["osp"]
OSP_ANNOTATION = "com.opensimulationplatform"
"""``ssc:Annotation type=`` of the OSP annotations."""


def qname(prefix: str, tag: str) -> str:
    """Clark notation ``{uri}tag`` of an element of namespace ``prefix`` (``qname("ssd",
    "System")``)."""
    return f"{{{NS[prefix]}}}{tag}"
