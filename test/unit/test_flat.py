"""ftx8_control.flat: a block's state is one flat vector; the named pieces are views of it."""
import dataclasses

import numpy as np
import pytest

from ftx8_control import flat


@flat.flat_fields([("a", (3,)), ("m", (2, 2)), ("s", ())])
@dataclasses.dataclass(slots=True)
class _S:
    tag: str
    S: np.ndarray


def test_layout_pack_views_and_replace():
    assert _S.SIZE == 8 and _S.LAYOUT["m"] == (3, 7, (2, 2))
    S = flat.pack(_S, a=[1, 2, 3], m=[[4, 5], [6, 7]], s=8)
    np.testing.assert_array_equal(S, np.arange(1.0, 9.0))
    x = _S("x", S)
    assert x.m.shape == (2, 2) and x.m[1, 0] == 6.0 and x.s == 8.0 and isinstance(x.s, float)
    x.m[0, 0] = -1.0                 # a view: writes reach S (what in-place test edits rely on)
    assert S[3] == -1.0
    y = flat.replace(x, a=np.zeros(3), tag="y")
    assert y.tag == "y" and np.all(y.a == 0.0) and np.array_equal(y.m, x.m)
    assert x.a[0] == 1.0             # the original is untouched
    with pytest.raises(TypeError, match=r"missing \['s'\]"):
        flat.pack(_S, a=[1, 2, 3], m=np.zeros((2, 2)))
