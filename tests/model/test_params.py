import pytest

from vesiflow.model.params import Params


def test_paper_defaults():
    p = Params()
    assert (p.Re, p.We, p.Wc, p.alpha, p.lam, p.c0, p.eps_cells) == (0.01, 1e-4, 0.3, 1.0, 1.0, 0.0, 1.5)
    assert p.delta_form == "renormalised" and p.boundary == "wall"
    assert Params.from_dict(p.to_dict()) == p


@pytest.mark.parametrize("field, value, match", [
    ("Re", 0.0, r"Re = 0.0 is out of range; allowed \(0, inf\)"),
    ("We", -1.0, r"We = -1.0 is out of range"),
    ("Wc", float("nan"), r"Wc = nan is out of range"),
    ("eps_cells", 5.0, r"eps_cells = 5.0 is out of range; allowed \[0.5, 4\]"),
    ("dt_safety", 1.5, r"dt_safety = 1.5 is out of range; allowed \(0, 1\]"),
    ("diagnostics_every", 2.5, r"diagnostics_every must be an integer"),
    ("Re", "fast", r"Re must be a number"),
    ("delta_form", "gauss", r"delta_form = 'gauss' is not allowed"),
    ("transport_scheme", "rk4", r"transport_scheme = 'rk4' is not allowed"),
    ("elastic_r0_transport", "yes", r"elastic_r0_transport must be true or false"),
])
def test_bad_values_name_the_field_and_range(field, value, match):
    with pytest.raises(ValueError, match=match):
        Params(**{field: value})


def test_unknown_keys_are_refused():
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['reynolds'\]"):
        Params.from_dict({"reynolds": 1.0})


def test_r0_transport_needs_the_variational_elastic_force():
    assert Params().elastic_r0_transport is False
    with pytest.raises(ValueError, match="elastic_r0_transport = true needs elastic_form = 'variational'"):
        Params(elastic_r0_transport=True, elastic_form="paper")


def test_ab2_needs_a_margin_below_one_half_with_the_selective_symbol():
    sel = dict(time_stepping="stabilised", stabiliser_symbol="selective", transport_scheme="ab2")
    assert Params(**sel, stabiliser_margin=0.49).transport_scheme == "ab2"
    with pytest.raises(ValueError, match=r"transport_scheme = 'ab2' needs stabiliser_margin < 0.5 .* got stabiliser_margin = 0.8"):
        Params(**sel, stabiliser_margin=0.8)
    Params(transport_scheme="ab2", stabiliser_margin=0.8)       # the explicit scheme has no cut
    with pytest.raises(ValueError, match=r"transport_scheme = 'ssp' is not allowed; choose one of \('euler', 'ssp-rk3', 'ab2'\)"):
        Params(transport_scheme="ssp")
