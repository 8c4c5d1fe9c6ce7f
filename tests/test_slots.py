"""Named slots for compiled kernels (:mod:`micropush.slots`)."""

from __future__ import annotations

import pytest

from micropush.slots import extends, pack, slots


def test_a_table_names_its_slots_in_order() -> None:
    table = slots("T", "a b c")
    assert (table.a, table.b, table.c) == (0, 1, 2) and table._fields == ("a", "b", "c")


def test_parameters_are_packed_by_name_never_by_position() -> None:
    table = slots("T", "a b c")
    assert pack(table, c=3.0, a=1.0, b=True).tolist() == [1.0, 1.0, 3.0]
    with pytest.raises(TypeError, match="missing c, unknown d"):
        pack(table, a=1.0, b=2.0, d=4.0)


def test_a_table_that_moves_a_shared_slot_is_refused() -> None:
    base = slots("Base", "x own_1 y")
    assert extends(slots("Ok", "x z y w"), base)._fields == ("x", "z", "y", "w")
    with pytest.raises(AssertionError, match=r"Moved.y is not at slot 2"):
        extends(slots("Moved", "x y z"), base)
