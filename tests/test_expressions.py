"""The expression language of constraints and ``--where``: what it computes, and every escape
refused before anything is evaluated (nothing typed or read from a file runs as code)."""

import numpy as np
import pytest

from swarm_jax.expressions import FUNCTIONS, MAX_DEPTH, ExpressionError, parse

NAMES = ("gains.c1", "gains.c2", "gains.r0", "escaped", "success", "scenario.name",
         "scenario.index")
VALUES = {"gains.c1": np.array([0.0, 1.0, 2.0, -0.5]), "gains.c2": np.array([1.0, 0.5, 3.0, 2.0]),
          "gains.r0": np.float64(20.0), "escaped": np.array([0.0, 1.0, np.nan, 0.0]),
          "success": np.array([True, False, True, False]),
          "scenario.name": np.array(["u_trap", "wall", "u_trap", "paper_u_trap"], object),
          "scenario.index": np.array([0, 2, 2, 1])}
c1, c2, esc = VALUES["gains.c1"], VALUES["gains.c2"], VALUES["escaped"]
ok, names = VALUES["success"], VALUES["scenario.name"]


def _holds(text, strings=True):
    return parse(text, NAMES, "test", strings=strings).holds(VALUES, 4)


@pytest.mark.parametrize("text, want", [
    ("gains.c1 < gains.c2", c1 < c2),
    ("-1 < gains.c1 < gains.c2", (-1 < c1) & (c1 < c2)),  # chained
    ("gains.c2 - gains.c1 >= 0.5", c2 - c1 >= 0.5),
    ("gains.c1 * 2 + 1 > gains.c2 ** 2 / 4 % 3", c1 * 2 + 1 > c2**2 / 4 % 3),
    ("-gains.c1 > +0", -c1 > 0),
    ("escaped == 0 and gains.c2 > 1", (esc == 0) & (c2 > 1)),
    ("escaped == 0 or not success", (esc == 0) | ~ok),
    ("not (gains.c1 > 0 and gains.c2 > 0)", ~((c1 > 0) & (c2 > 0))),
    ("gains.c1 > 0 & gains.c2 > 0", (c1 > 0) & (c2 > 0)),  # pandas' spelling and precedence
    ("gains.c1 > 1 | ~success", (c1 > 1) | ~ok),
    ("success", ok),
    ("escaped != escaped", np.isnan(esc)),  # NaN compares unequal, as in pandas
    ("`scenario.name` == 'u_trap'", names == "u_trap"),
    ("scenario.name == \"u_trap\" and `scenario.index` == 2", (names == "u_trap")
     & (VALUES["scenario.index"] == 2)),
    ("'wall' == scenario.name", names == "wall"),
    ("scenario.name in ['wall', 'paper_u_trap']", np.isin(names, ["wall", "paper_u_trap"])),
    ("scenario.index not in (0, 1)", ~np.isin(VALUES["scenario.index"], [0, 1])),
    ("abs(gains.c1) > 0.4", np.abs(c1) > 0.4),
    ("sqrt(gains.r0) > 4 and exp(0) == 1 and log(gains.r0) > 2", np.full(4, True)),
    ("min(gains.c1, gains.c2, 0.8) == gains.c1", np.minimum(np.minimum(c1, c2), 0.8) == c1),
    ("max(gains.c1, gains.c2) == gains.c2", np.maximum(c1, c2) == c2),
    ("10 ** 10 ** 10 > gains.c1", np.full(4, True)),  # float64: inf, no huge integer
    ("log(gains.c1) < 1", np.array([True, True, True, False])),  # log(0) = -inf; log(<0) NaN
    ("True", np.full(4, True)),
])
def test_the_language_computes_element_wise(text, want):
    assert np.array_equal(_holds(text), want), text


def test_the_names_read_are_reported_in_order():
    e = parse("gains.c2 > gains.c1 and `gains.c2` < 5 and gains.r0 > 1", NAMES, "t")
    assert e.names == ("gains.c2", "gains.c1", "gains.r0")


#: Where a payload that ran would leave a file (replaced by a path of the test's own)
MARKER = "MARKER_PATH"
#: The classic escape from ``eval(text, {"__builtins__": {}})``: it reaches os.system
SUBCLASSES_WALK = ("[c for c in ().__class__.__base__.__subclasses__() if c.__name__ == "
                   "'catch_warnings'][0]()._module.__builtins__['__import__']('os')"
                   f".system('touch {MARKER}') == 0")

#: Escapes and other constructs outside the language, with the construct each refusal names.
REFUSED = [
    ("().__class__.__base__.__subclasses__()", "a call of ().__class__.__base__.__subclasses__"),
    (SUBCLASSES_WALK, "a call of [c for c in ().__class__.__base__.__subclasses__()..."),
    (f"__import__('os').system('touch {MARKER}')", "a call of __import__('os').system"),
    ("__import__ == 0", "unknown name '__import__'"),
    ("__builtins__ == 0", "unknown name '__builtins__'"),
    ("gains.c1.__class__ == 0", "unknown name 'gains.c1.__class__'"),
    ("gains.__dict__ == 0", "unknown name 'gains.__dict__'"),
    ("(1).real == 1", "attribute access (1 .real)"),
    ("'a'.upper() == 'A'", "a call of 'a'.upper"),
    ("().__class__ == 0", "attribute access (().__class__)"),
    (f"(lambda: __import__('os').system('touch {MARKER}'))() == 0", "a call of lambda: __import__"),
    ("(lambda: 1) == 0", "lambda is not part of the language"),
    ("[c for c in (1, 2)] == 0", "comprehension is not part of the language"),
    ("{c for c in (1, 2)} == 0", "comprehension is not part of the language"),
    ("(c for c in (1, 2)) == 0", "comprehension is not part of the language"),
    ("gains.c1[0] > 0", "subscript is not part of the language"),
    ("f'{gains.c1}' == 'x'", "f-string is not part of the language"),
    ("open('x') == 0", "a call of open"),
    ("eval('1') == 1", "a call of eval"),
    ("exec('1') == 1", "a call of exec"),
    ("getattr(gains, 'c1') > 0", "a call of getattr"),
    ("abs.__self__ == 0", "unknown name 'abs.__self__'"),
    ("abs(x=1) > 0", "keyword arguments in the call of abs"),
    ("abs(*gains.c1) > 0", "starred arguments in the call of abs"),
    ("max(gains.c1) > 0", "max takes 2 or more arguments, got 1"),
    ("sqrt(gains.c1, 2) > 0", "sqrt takes 1 arguments, got 2"),
    ("gains.c1 if success else gains.c2", "if-else is not part of the language"),
    ("(x := 1) > 0", "assignment (:=) is not part of the language"),
    ("escaped == @x", "'@' (a variable of the caller) is not part of the language"),
    ("@__builtins__ == 0", "'@' (a variable of the caller)"),
    ("gains.c1 @ gains.c2", "'@' (a variable of the caller)"),
    ("gains.c1 // 2 > 0", "the operator FloorDiv is not part of the language"),
    ("gains.c1 << 2 > 0", "the operator LShift is not part of the language"),
    ("gains.c1 is None", "the comparison Is"),
    ("b'x' == escaped", "the literal b'x'"),
    ("None == escaped", "the literal None"),
    ("1j == escaped", "the literal 1j"),
    ("scenario.name in scenario.name", "'in' needs a bracketed list of literals"),
    ("{'a': 1} == 0", "dict is not part of the language"),
    ("[1, 2] == 0", "list is not part of the language"),
    ("'%999999999d' % 1 == 'x'", "the string '%999999999d' outside a comparison"),
    ("`__import__` == 0", "unknown name '__import__'"),
    ("`gains.c1", "a backtick without its closing one"),
    ("-" * (MAX_DEPTH + 5) + "1 < 0", f"nested deeper than {MAX_DEPTH}"),
    ("x" * 3000, "longer than 2000 characters"),
]


@pytest.mark.parametrize("text, construct", REFUSED, ids=[t[:40] for t, _ in REFUSED])
def test_escapes_and_other_constructs_are_refused_before_evaluation(text, construct):
    with pytest.raises(ExpressionError) as info:
        parse(text, NAMES, "--where", strings=True)
    message = str(info.value)
    assert message.startswith("--where: ") and construct in message, message
    assert "\n" not in message
    shown = text if len(text) <= 120 else text[:100] + "..."
    assert repr(shown) in message  # the expression, as it was given


def test_no_payload_ran(tmp_path):
    """The payloads above were refused by the parser alone: none created its marker."""
    marker = tmp_path / "ran"
    for text, _ in REFUSED:
        with pytest.raises(ExpressionError):
            parse(text.replace(MARKER, str(marker)), NAMES, "t", strings=True)
    assert not marker.exists()


def test_strings_only_where_allowed_and_syntax_errors():
    with pytest.raises(ExpressionError, match="is refused: the string 'u_trap': no strings"):
        parse("scenario.name == 'u_trap'", NAMES, "c")
    with pytest.raises(ExpressionError, match=r"^c: 'gains.c1 <' cannot be parsed \(invalid"):
        parse("gains.c1 <", NAMES, "c")
    with pytest.raises(ExpressionError, match="cannot be parsed"):
        parse("gains.c1 < 1\x00", NAMES, "c")
    with pytest.raises(ExpressionError, match="is not text"):
        parse(["gains.c1 < 1"], NAMES, "c")


def test_evaluation_failures_are_refusals_too():
    with pytest.raises(ExpressionError, match="is not a condition: it gives float64"):
        _holds("gains.c1 + 1")
    with pytest.raises(ExpressionError, match="does not evaluate"):
        _holds("scenario.name < 1")  # strings against numbers
    with pytest.raises(ExpressionError, match=r"reads \['gains.c1'\], which have no values"):
        parse("gains.c1 > 0", NAMES, "t").holds({}, 4)


def test_the_functions_are_the_documented_ones():
    assert set(FUNCTIONS) == {"abs", "min", "max", "sqrt", "log", "exp"}
