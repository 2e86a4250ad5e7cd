# scm-sco: a class a world file defines is a subclass of every class above it (the ontology's own
# classes are compiled into the tables).
# A template: the reasoner fills in ?delta, the graph of the statements new since the last round
# (the asserted graph in the first), and ?fresh, a new graph for what the rule concludes. What
# is known already, or about a resource the world does not describe, the reasoner drops after the round.
PREFIX rule: <https://w3id.org/agrikb/rules#>
PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>
INSERT { GRAPH ?fresh { ?class rdfs:subClassOf ?super } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED ?delta USING NAMED <urn:agrikb:graph:rules>
WHERE {
  { SELECT DISTINCT ?class WHERE { GRAPH ?delta { ?class rdfs:subClassOf ?anyClass } } }
  GRAPH <urn:agrikb:graph:rules> { ?class rule:super ?super }
}
