# scm-cls, scm-eqc1: a class a world file defines is its own subclass and its own equivalent.
# A template: the reasoner fills in ?delta, the graph of the statements new since the last round
# (the asserted graph in the first), and ?fresh, a new graph for what the rule concludes. What
# is known already, or about a resource the world does not describe, the reasoner drops after the round.
PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>
PREFIX owl:  <http://www.w3.org/2002/07/owl#>
INSERT { GRAPH ?fresh { ?class rdfs:subClassOf ?class ; owl:equivalentClass ?class } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED ?delta USING NAMED <urn:agrikb:graph:rules>
WHERE {
  { SELECT DISTINCT ?class WHERE { GRAPH ?delta { ?class rdfs:subClassOf ?anyClass } FILTER (isIRI(?class)) } }
}
