"""The GMM plane classifier: the choice of M, p_min^k, complex-over-elementary, recursive plane
clustering, and the shipped model recognising sim scenes."""

from __future__ import annotations

import numpy as np

from navaid_plugins.gmm_recognizer.clustering import _groups
from navaid_plugins.gmm_recognizer.evaluation import scene_success
from navaid_plugins.gmm_recognizer.gmm import CLASS_HLF, CLASSES, train_object_gmm
from navaid_plugins.gmm_recognizer.model import load_model
from navaid_plugins.gmm_recognizer.recognizer import recognise

from .conftest import labelled


def test_components_are_added_until_the_density_stops_changing():
    rng = np.random.default_rng(0)
    one = rng.normal([1.0, 2.0, 3.0], 0.1, (400, 3))
    three = np.concatenate([rng.normal(c, 0.05, (200, 3)) for c in ([0, 0, 0], [1, 0, 0], [0, 1, 1])])
    g1 = train_object_gmm("wall", one)
    g3 = train_object_gmm("wall", three)
    assert g1.M <= 2
    assert g3.M >= 3
    # p_min^k: all but the 2 % least likely training vectors are accepted
    for g, x in ((g1, one), (g3, three)):
        accepted = np.mean(g.log_density(x) >= g.log_p_min)
        assert 0.97 <= accepted <= 0.99
        assert g.confidence(float(g.log_density(g.means[:1])[0])) > 0.5


def test_complex_plane_overrides_elementary_plane():
    clf = load_model()
    door = clf.gmms["doorway"]
    x = door.means[np.argmax(door.weights)]  # a typical HLF-1 vector [O, A, H, d]
    label = clf.classify(x[:3], {CLASS_HLF["doorway"]: x})
    assert label.cls == "doorway" and label.hlf == 1
    alone = clf.classify(x[:3], {})
    assert alone.cls in ("wall", None)


def test_recursive_plane_clustering_follows_q():
    Q = np.zeros((5, 5), bool)
    Q[0, 1] = Q[2, 1] = True  # 0-1-2 linked (either direction), 3 alone, 4 not a member
    Q[3, 4] = True
    assert _groups([0, 1, 2, 3], Q) == [[0, 1, 2], [3]]


def test_shipped_model_recognises_type2_scenes():
    clf = load_model()
    hits = {}
    for cls in ("hallway", "ground", "wall", "parallelepiped"):
        hits[cls] = 0
        for i in range(3):
            lf = labelled(cls, i)
            hits[cls] += scene_success(recognise(lf.frame, clf), lf.class_labels, cls)
    # measured on 30 Type II scenes per class: ground, wall and hallway 1.0, parallelepiped 0.8
    assert hits["ground"] == 3 and hits["wall"] == 3
    assert hits["hallway"] >= 2 and hits["parallelepiped"] >= 2
    assert sum(hits.values()) >= 10
    assert set(CLASSES) == set(clf.gmms)


def test_wall_gmm_caps_area_and_height():
    """The wall GMM evaluates A and H capped at its training's 90th percentile (a whole wall seen
    from the head is larger than most training walls and no less a wall); O is not capped."""
    clf = load_model()
    g = clf.gmms["wall"]
    assert np.isinf(g.caps[0]) and np.isfinite(g.caps[1:]).all()
    big = np.array([np.pi / 2, 3 * g.caps[1], 2 * g.caps[2]])
    assert float(g.log_density(big)[0]) == float(g.log_density(np.array([np.pi / 2, *g.caps[1:]]))[0])
    assert clf.classify(big, {}).cls == "wall"
    assert np.isinf(clf.gmms["ground"].caps[2])  # a ground's height is not capped


def test_table_gmm_caps_area_only():
    """The table GMM evaluates the HLF-6 vector's A capped at its training's 90th percentile (a
    top larger than most training tops is no less a table top); O, H and d are not capped."""
    g = load_model().gmms["table"]
    assert np.isfinite(g.caps[1]) and np.isinf(g.caps[[0, 2, 3]]).all()
    top = np.array([0.0, 3 * g.caps[1], 0.72, 0.72])
    assert float(g.log_density(top)[0]) == float(g.log_density(np.array([0.0, g.caps[1], 0.72, 0.72]))[0])
    assert float(g.log_density(top)[0]) > g.log_p_min
