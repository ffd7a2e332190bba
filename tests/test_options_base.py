"""The options base: check() at construction, with_() a checked copy, validators that name the setting
with the struct's prefix, and frozen subclasses only."""
import dataclasses
from typing import Optional, Tuple

import pytest

from dmvsnet.errors import DMVSNetError
from dmvsnet.options import Options


@dataclasses.dataclass(frozen=True)
class Demo(Options):
    PREFIX = "demo"

    count: int = 2
    size: Optional[int] = None
    scale: float = 1.0
    weight: float = 0.0
    conf: Tuple[float, ...] = (0.5,)
    kind: str = "a"
    device: str = "cpu"

    def check(self) -> "Demo":
        self.require_int("count", at_least=2, why=" (a pair)")
        self.require_int("size", at_least=32, optional=True)
        self.require_positive("scale")
        self.require_non_negative("weight")
        self.require_in_range("conf", 0, 1, values=self.conf)
        self.require_one_of("kind", ("a", "b"))
        self.require_device()
        return self


@pytest.mark.parametrize("changes, message", [
    ({"count": 1}, "demo: count must be an integer of at least 2 (a pair), got 1"),
    ({"count": True}, "demo: count must be an integer"),
    ({"count": 2.0}, "demo: count must be an integer"),
    ({"size": 16}, "demo: size must be None or an integer of at least 32, got 16"),
    ({"scale": 0.0}, "demo: scale must be positive, got 0.0"),
    ({"scale": float("inf")}, "demo: scale must be positive"),
    ({"weight": -1.0}, "demo: weight must be a number of at least 0"),
    ({"conf": (0.5, 1.5)}, "demo: conf must be in [0, 1], got [0.5, 1.5]"),
    ({"conf": ()}, "demo: conf must be in"),
    ({"kind": "c"}, "demo: unknown kind 'c'; choose from a, b"),
    ({"device": "cuda:"}, "demo: device must be cpu, cuda or cuda:N, got 'cuda:'"),
])
def test_validators_name_the_setting_with_the_prefix(changes, message):
    for make in (lambda: Demo(**changes), lambda: Demo().with_(**changes)):
        with pytest.raises(DMVSNetError) as refused:
            make()
        assert str(refused.value).startswith(message)


def test_with_returns_a_checked_copy():
    demo = Demo()
    copy = demo.with_(count=3, size=64, device="cuda:1")
    assert (copy.count, copy.size, copy.device) == (3, 64, "cuda:1") and demo.count == 2
    assert Demo().check() == Demo()


def test_subclasses_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        Demo().count = 3
    with pytest.raises(TypeError):
        @dataclasses.dataclass
        class Loose(Options):
            value: int = 0


def test_type_check_names_what_was_given():
    @dataclasses.dataclass(frozen=True)
    class Outer(Options):
        inner: object = None

        def check(self) -> "Outer":
            self.require_type("inner", Demo)
            return self

    assert isinstance(Outer(Demo()).inner, Demo)
    with pytest.raises(DMVSNetError, match="^inner must be a Demo, got str$"):  # (no prefix: none set)
        Outer("x")
