"""The agrikb ontology namespace, as a typed rdflib namespace.

Kept in step with ``ontology/agrikb.ttl`` by ``tests/test_ontology.py``: a term used here that the
ontology does not define fails at import of the attribute, and a term the ontology adds fails the test.
"""

from rdflib.namespace import DefinedNamespace, Namespace
from rdflib.term import URIRef


class AGK(DefinedNamespace):
    """Terms of ``https://w3id.org/agrikb/ontology#``."""

    _fail = True
    _NS = Namespace("https://w3id.org/agrikb/ontology#")

    Action: URIRef
    ActionSkill: URIRef
    AnchorTargetConnection: URIRef
    Arm: URIRef
    Box: URIRef
    Camera: URIRef
    Cutter: URIRef
    Derivation: URIRef
    DerivedValue: URIRef
    DetachesTarget: URIRef
    Detection: URIRef
    DetectionSkill: URIRef
    DiscoversObjects: URIRef
    Disturbance: URIRef
    Effect: URIRef
    EndEffector: URIRef
    EnvironmentObject: URIRef
    ForceBalance: URIRef
    ForceTorqueSensor: URIRef
    Frame: URIRef
    Greenhouse: URIRef
    Gripper: URIRef
    Ground: URIRef
    HoldsTarget: URIRef
    Hypothesis: URIRef
    Joint: URIRef
    JointEncoder: URIRef
    Leaf: URIRef
    Link: URIRef
    Load: URIRef
    MaximumPressure: URIRef
    MeasuredValue: URIRef
    MeasuresQuality: URIRef
    MovesBase: URIRef
    NominalValue: URIRef
    Origin: URIRef
    Peduncle: URIRef
    PhysicalModel: URIRef
    PhysicalObject: URIRef
    PhysicalRelation: URIRef
    PlacesHeld: URIRef
    Plan: URIRef
    Plant: URIRef
    PlantOrgan: URIRef
    Pot: URIRef
    PriorKnowledge: URIRef
    Quality: URIRef
    QualityProperty: URIRef
    QualityValue: URIRef
    Relation: URIRef
    RelationValue: URIRef
    Resolution: URIRef
    Robot: URIRef
    RobotAtTarget: URIRef
    RobotBase: URIRef
    RobotComponent: URIRef
    RobotTargetRelation: URIRef
    Sensor: URIRef
    Skill: URIRef
    SkillExecution: URIRef
    SkillFailure: URIRef
    SpatialOcclusion: URIRef
    Stem: URIRef
    StemObstruction: URIRef
    Task: URIRef
    TaskCondition: URIRef
    Tomato: URIRef
    TopographicRelation: URIRef
    TopologicalRelation: URIRef
    Truss: URIRef
    ValueConflict: URIRef
    VisualOcclusion: URIRef
    Wire: URIRef
    WorldFrame: URIRef
    actionTarget: URIRef
    actions: URIRef
    ambiguityMargin: URIRef
    anchor: URIRef
    appliesTo: URIRef
    associatedWith: URIRef
    attachedTo: URIRef
    blockedBy: URIRef
    candidate: URIRef
    conditionFocus: URIRef
    conditionShape: URIRef
    conflictOf: URIRef
    connection: URIRef
    connects: URIRef
    covXX: URIRef
    covXY: URIRef
    covXZ: URIRef
    covYY: URIRef
    covYZ: URIRef
    covZZ: URIRef
    currentQualityValue: URIRef
    currentSigma: URIRef
    currentValue: URIRef
    decidedBy: URIRef
    desiredState: URIRef
    detectedClass: URIRef
    distance: URIRef
    distance2: URIRef
    driftRate: URIRef
    duration: URIRef
    executedSkill: URIRef
    executionTarget: URIRef
    failedAt: URIRef
    failedSkill: URIRef
    failedTarget: URIRef
    fieldOfView: URIRef
    fusionGate: URIRef
    halfAngle: URIRef
    hasPart: URIRef
    hypothesisOf: URIRef
    inFrame: URIRef
    infersAttachment: URIRef
    initialPlan: URIRef
    initialState: URIRef
    instancesOf: URIRef
    invariant: URIRef
    keepsWithin: URIRef
    kept: URIRef
    locates: URIRef
    maxHypotheses: URIRef
    measures: URIRef
    model: URIRef
    motionNoise: URIRef
    name: URIRef
    noise: URIRef
    obtains: URIRef
    offsetSigma: URIRef
    offsetX: URIRef
    offsetY: URIRef
    offsetZ: URIRef
    organClass: URIRef
    outcome: URIRef
    partClass: URIRef
    partOf: URIRef
    planFor: URIRef
    postcondition: URIRef
    precondition: URIRef
    preference: URIRef
    priorSigma: URIRef
    quality: URIRef
    qualityOf: URIRef
    qualityProperty: URIRef
    range: URIRef
    reach: URIRef
    reads: URIRef
    readsFrom: URIRef
    rejected: URIRef
    relativeTo: URIRef
    resolves: URIRef
    revision: URIRef
    ripeness: URIRef
    scans: URIRef
    searchDepth: URIRef
    searchRadius: URIRef
    sigma: URIRef
    sigmaConstant: URIRef
    sigmaPerMetre: URIRef
    sigmaPerSquareMetre: URIRef
    skill: URIRef
    source: URIRef
    target: URIRef
    taskObject: URIRef
    trust: URIRef
    usesSensor: URIRef
    usesTool: URIRef
    valueOf: URIRef
    valueOfQuality: URIRef
    weight: URIRef
    within: URIRef
    x: URIRef
    y: URIRef
    z: URIRef


#: Namespace of the objects, relations and values of a world model.
ID = Namespace("https://w3id.org/agrikb/id/")

#: Named graphs that keep asserted facts, inferred facts, provenance and the ontology apart.
GRAPH = Namespace("urn:agrikb:graph:")

# Predicates that hold a relation's current value. No ontology axiom reasons over them, so they are
# kept out of the reasoner's input and changing a value does not make the inferred graph stale.
VALUE_PREDICATES = frozenset({AGK.x, AGK.y, AGK.z, AGK.distance, AGK.currentSigma, AGK.currentValue})
