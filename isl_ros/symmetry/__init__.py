"""Symmetries of the inverse statics mapping G: q -> tau (paper Sec. IV).  Plain numpy/scipy, no ROS.

One module per job, in the paper's words:

* :mod:`.angles`: wrapped angles on the torus, sign patterns Upsilon = diag(delta) (Eq. 7);
* :mod:`.profiles`: spline torque profiles with zero end derivatives (Alg. 3 l. 5-6);
* :mod:`.discovery`: :class:`SymmetryDiscovery`, Alg. 3 as an ask/tell state machine;
* :mod:`.relations`: :class:`PrimaryRelation` q_s = A q_r + d (Eq. 8 with N = I, M = -A),
  snapping to the exact form, checks, relation sets as rows of ``wire.RELATIONS``;
* :mod:`.relation_learning`: :func:`learn_primary_relations` by multiple linear regression
  over many tau* (:class:`RelationSearch` configures it);
* :mod:`.group`: the exploitation: :func:`augment` (n_sym samples from one), the group the
  relations generate, and the :class:`BCTS` (Sec. V-B-1) as its fundamental domain;
* :mod:`.analytic`: analytic references of the simulated robots -- evaluation and tests only,
  fenced off: it is not imported here, and nothing on the learning side imports it.
"""
from isl_ros.symmetry.angles import TWO_PI, angle_dist, sign_key, sign_patterns, wrap_angle
from isl_ros.symmetry.discovery import DiscoveryAction, DiscoveryResult, SymmetryDiscovery
from isl_ros.symmetry.group import BCTS, augment, augment_batch, bcts_for, close_group, restrict_to_bcts
from isl_ros.symmetry.profiles import generate_torque_profile, torque_profile, uniform_box_p_tau
from isl_ros.symmetry.relation_learning import (RelationLearningResult, RelationSearch, learn_primary_relations,
                                                relations_to_publish, resolve_contradictions)
from isl_ros.symmetry.relations import (PrimaryRelation, check_relations, identity_relation, relations_from_rows,
                                        relations_to_rows, snap_relation)

__all__ = ['TWO_PI', 'angle_dist', 'sign_key', 'sign_patterns', 'wrap_angle', 'DiscoveryAction', 'DiscoveryResult',
           'SymmetryDiscovery', 'BCTS', 'augment', 'augment_batch', 'bcts_for', 'close_group', 'restrict_to_bcts',
           'generate_torque_profile', 'torque_profile', 'uniform_box_p_tau', 'RelationLearningResult',
           'RelationSearch', 'learn_primary_relations', 'relations_to_publish', 'resolve_contradictions',
           'PrimaryRelation', 'check_relations', 'identity_relation', 'relations_from_rows', 'relations_to_rows',
           'snap_relation']
