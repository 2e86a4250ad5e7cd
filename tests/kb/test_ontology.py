"""The ontology file: in step with the Python namespace, documented, aligned, inside OWL 2 RL."""

from __future__ import annotations

import owlrl
import pytest
from rdflib import OWL, RDF, RDFS, Graph, Namespace, URIRef
from rdflib.namespace import SKOS

from agrikb.kb.namespace import AGK
from agrikb.resources import data_files

OBO = Namespace("http://purl.obolibrary.org/obo/")
NS = str(AGK)


@pytest.fixture(scope="module")
def ontology() -> Graph:
    g = Graph()
    for f in data_files("ontology", ".ttl"):
        g.parse(data=f.read_text(encoding="utf-8"), format="turtle")
    return g


def _terms(g: Graph) -> set[str]:
    return {str(s)[len(NS):] for s in g.subjects() if isinstance(s, URIRef) and str(s).startswith(NS)}


def test_namespace_lists_exactly_the_ontology_terms(ontology: Graph) -> None:
    declared = set(AGK.__annotations__)
    assert declared == _terms(ontology)


def test_namespace_refuses_unknown_terms() -> None:
    assert AGK.Truss == URIRef(NS + "Truss")
    with pytest.raises(AttributeError):
        AGK.Trus  # noqa: B018


def test_every_term_has_a_label_and_a_definition(ontology: Graph) -> None:
    missing = [t for t in _terms(ontology)
               if (URIRef(NS + t), RDFS.label, None) not in ontology
               or (URIRef(NS + t), SKOS.definition, None) not in ontology]
    assert missing == []


@pytest.mark.parametrize(("cls", "po"), [("Stem", "PO_0009047"), ("Peduncle", "PO_0009053"),
                                          ("Truss", "PO_0006342"), ("Leaf", "PO_0025034"),
                                          ("Tomato", "PO_0009001")])
def test_plant_organs_are_aligned_to_plant_ontology(ontology: Graph, cls: str, po: str) -> None:
    assert (AGK[cls], RDFS.subClassOf, OBO[po]) in ontology


def test_mereology_and_topology_axioms(ontology: Graph) -> None:
    assert (AGK.partOf, RDF.type, OWL.TransitiveProperty) in ontology
    assert (AGK.hasPart, RDF.type, OWL.TransitiveProperty) in ontology
    assert (AGK.partOf, OWL.inverseOf, AGK.hasPart) in ontology
    assert (AGK.connects, RDF.type, OWL.SymmetricProperty) in ontology
    assert (AGK.attachedTo, RDFS.subPropertyOf, AGK.connects) in ontology
    chain = ontology.value(AGK.partOf, OWL.propertyChainAxiom)
    assert list(ontology.items(chain)) == [AGK.attachedTo, AGK.partOf]


# The constructs this ontology may use; all are inside the OWL 2 RL profile. A construct outside
# this list (an existential on a superclass, a union, a cardinality above one) fails the test.
RL_PREDICATES = {RDF.type, RDFS.subClassOf, RDFS.subPropertyOf, RDFS.domain, RDFS.range, OWL.inverseOf,
                 OWL.propertyChainAxiom, RDF.first, RDF.rest, RDFS.label, RDFS.comment, SKOS.definition,
                 OWL.versionInfo, URIRef("http://purl.org/dc/terms/description")}
RL_TYPES = {OWL.Class, OWL.ObjectProperty, OWL.DatatypeProperty, OWL.TransitiveProperty,
            OWL.SymmetricProperty, OWL.FunctionalProperty, OWL.Ontology, OWL.AnnotationProperty}


def test_ontology_stays_in_the_rl_constructs(ontology: Graph) -> None:
    # An annotation (the prior uncertainty of a class of values, say) carries no semantics in OWL.
    annotations = set(ontology.subjects(RDF.type, OWL.AnnotationProperty))
    assert {p for p in ontology.predicates()} <= RL_PREDICATES | annotations
    types = {o for s, o in ontology.subject_objects(RDF.type) if not str(o).startswith(NS)}
    assert types <= RL_TYPES


def test_ontology_alone_is_consistent(ontology: Graph) -> None:
    g = Graph()
    for t in ontology:
        g.add(t)
    owlrl.DeductiveClosure(owlrl.OWLRL_Semantics).expand(g)
    assert (None, RDF.type, OWL.Nothing) not in g
    errors = list(g.objects(None, URIRef("http://www.daml.org/2002/03/agents/agent-ont#error")))
    assert errors == []
