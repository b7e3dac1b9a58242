"""Declarations: methods and families by keyword, their checks, and the run.json record of a
family read back exactly as declared."""

from __future__ import annotations

import json

import pytest

from bench.registry import ExtraTable, Family, InputError, Method, Metric, Outcome, families
from bench.results import describe_family, family_records


def _prep(ctx):
    return lambda: None


def _family(**over) -> Family:
    kw = dict(
        name="toy",
        doc="a toy family",
        params=(),
        build=lambda p: p,
        methods=(Method(name="closed_form", prepare=_prep),),
        evaluate=lambda ctx, out: Outcome(),
        metrics=(Metric("err", "m", "lower", "error"),),
        instances={"one": {}},
    )
    return Family(**{**kw, **over})


def test_methods_and_families_are_declared_by_keyword():
    with pytest.raises(TypeError):
        Method("closed_form", _prep)  # positional: refused
    m = Method(name="closed_form", prepare=_prep)
    assert m.backends == ("numpy",) and m.default_backend == "numpy"
    assert (
        Method(name="peer", prepare=_prep, backends=("rtb:ik_LM",)).default_backend == "rtb:ik_LM"
    )
    with pytest.raises(ValueError, match="default_backend"):
        Method(name="qp", prepare=_prep, backends=("qp",))  # a kind names no one backend
    with pytest.raises(ValueError, match="identifier"):
        Method(name="not a name", prepare=_prep)
    fam = _family()
    assert list(fam.methods) == ["closed_form"]  # the table is built from m.name
    with pytest.raises(TypeError):
        Family("toy", "doc", (), None, {}, None, (), {})


def test_metric_columns_are_checked():
    with pytest.raises(ValueError, match="repeat or shadow"):
        _family(metrics=(Metric("solve_time_s", "s"),))  # the harness's own column
    with pytest.raises(ValueError, match="repeat or shadow"):
        _family(metrics=(Metric("err"), Metric("err")))
    with pytest.raises(ValueError, match="direction"):
        Metric("err", "m", "smaller")


def test_run_json_record_reads_back_as_declared():
    for fam in [
        *families().values(),
        _family(tables=(ExtraTable("toy_detail", ("a", "b"), "c", "a", "b"),)),
    ]:
        insts = {name: {"x": [1.0, 2.0]} for name in fam.instances}
        meta = json.loads(json.dumps({"families": {fam.name: describe_family(fam, insts)}}))
        rec = family_records(meta)[fam.name]
        assert rec.metrics == fam.metrics
        assert rec.methods == tuple(fam.methods)
        assert rec.peers == {m.name for m in fam.methods.values() if m.peer}
        assert rec.tables == fam.tables and rec.report == fam.report
        assert rec.instances == insts
    assert family_records({}) == {} and family_records({"families": {"x": 3}}) == {}


# ---------------------------------------------------------------- method specs (issue 28 §1)


def test_a_list_of_specs_splits_at_the_commas_outside_parentheses():
    from bench.registry import method_specs, split_specs

    assert split_specs("qp_tube(k_w=10),qp_tube(k_w=100)") == [
        "qp_tube(k_w=10)",
        "qp_tube(k_w=100)",
    ]
    assert split_specs(" lm(schedule=chan,k=0.1) , dls,") == ["lm(schedule=chan,k=0.1)", "dls"]
    assert method_specs(["qp_tube(k_w=10|100,tube=0.5|0.9)", "dls"]) == [
        "qp_tube(k_w=10,tube=0.5)",
        "qp_tube(k_w=10,tube=0.9)",
        "qp_tube(k_w=100,tube=0.5)",
        "qp_tube(k_w=100,tube=0.9)",
        "dls",
    ]
    with pytest.raises(InputError, match="empty alternative"):
        method_specs("qp_tube(k_w=10||100)")


def test_a_label_states_every_parameter_it_was_given_also_at_its_default():
    from bench.registry import get_family, resolve_method

    fam = get_family("redundancy")
    default = next(p.default for p in fam.methods["qp_tube"].params if p.name == "beta")
    assert resolve_method(fam, "qp_tube")[2] == "qp_tube"
    assert resolve_method(fam, f"qp_tube(beta={default:g})")[2] == f"qp_tube(beta={default:g})"
    assert resolve_method(fam, "qp_tube(tube=0.9,k_w=10)")[2] == "qp_tube(k_w=10,tube=0.9)"


def test_labels_of_older_runs_match_the_labels_that_state_default_values():
    from bench.registry import align_labels, get_family, match_label, method_defaults

    d = method_defaults(get_family("redundancy"))
    beta = next(p.default for p in get_family("redundancy").methods["qp_tube"].params
                if p.name == "beta")  # fmt: skip
    assert d["qp_tube"]["beta"] == f"{beta:g}"
    assert match_label(f"qp_tube(beta={beta:g})", d) == "qp_tube"
    assert match_label(f"qp_tube(beta={beta:g},tube=0.5)", d) == "qp_tube(tube=0.5)"
    assert match_label("qp_tube(k_w=10)", d) == "qp_tube(k_w=10)"
    old = {
        ("redundancy", "i", "qp_tube", "b", "default"): 1,
        ("redundancy", "i", "pinv", "b", "default"): 2,
    }
    new = {
        ("redundancy", "i", f"qp_tube(beta={beta:g})", "b", "default"): 3,
        ("redundancy", "i", "pinv", "b", "default"): 4,
    }
    assert set(align_labels(old, new, {"redundancy": d})) == set(new)
    # without the defaults (a run.json of before), nothing is renamed
    assert set(align_labels(old, new, {})) == set(old)


@pytest.mark.parametrize(
    ("family", "spec", "ok"),
    [("ik_tracking", "dls(k=0.01)", True), ("ik_targets", "dls(lam=0.1)", True),
     ("ik_targets", "dls(k=0.01)", False), ("ik_tracking", "dls(lam=0.1)", False)],
)  # fmt: skip
def test_a_spec_is_resolved_in_its_family_and_an_error_names_that_family_s_parameters(
    family, spec, ok
):
    from bench.registry import get_family, resolve_method

    fam = get_family(family)
    if ok:
        assert resolve_method(fam, spec)[2] == spec
        return
    with pytest.raises(InputError) as e:
        resolve_method(fam, spec)
    msg = str(e.value)
    own = [p.name for p in fam.methods["dls"].params]
    assert msg.startswith(f"family {family}: method dls: unknown parameter")
    assert all(f"{p} (float" in msg for p in own), msg
