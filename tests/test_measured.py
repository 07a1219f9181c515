"""CSV loaders of measured data (adrc_design.measured): formats, and one-line errors naming the
file, the line and the column."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from adrc_design.measured import (
    MIN_FRD_POINTS,
    ForcMeasurement,
    MeasuredDataError,
    MeasuredFRD,
    load_forc,
    load_frd,
    load_scenario_file,
    load_step,
)


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _frd_rows(w, P):
    return "\n".join(f"{wi:.17g},{z.real:.17g},{z.imag:.17g}" for wi, z in zip(w, P))


W = np.geomspace(10.0, 1e4, 9)
P = 1e6 / (1j * W) ** 2 * np.exp(-1j * W * 1e-5)


def test_frd_formats_agree(tmp_path):
    a = load_frd(_write(tmp_path, "a.csv", "omega_rad_s,re,im\n" + _frd_rows(W, P)))
    mag = np.abs(P)
    ph = np.rad2deg(np.unwrap(np.angle(P)))
    hz = W / (2 * math.pi)
    b = load_frd(_write(tmp_path, "b.csv", "# a comment line\nfreq_hz,mag,phase_deg\n\n" + "\n".join(
        f"{f:.17g},{m:.17g},{p:.17g}" for f, m, p in zip(hz, mag, ph))))
    c = load_frd(_write(tmp_path, "c.csv", "phase_deg,mag_db,freq_hz,extra\n" + "\n".join(
        f"{p:.17g},{20 * math.log10(m):.17g},{f:.17g},x" for f, m, p in zip(hz, mag, ph))))
    for d in (a, b, c):
        np.testing.assert_allclose(d.omega, W, rtol=1e-14)
        np.testing.assert_allclose(d.response, P, rtol=1e-12)
    assert a.rows == 9 and a.columns == ("omega_rad_s", "re", "im")
    assert c.columns == ("freq_hz", "mag_db", "phase_deg")
    assert b.lines[0] == 4  # comment, header, blank line skipped: first data row is line 4
    assert "9 points" in a.describe() and "rad/s" in a.describe()
    frd = a.frd()
    np.testing.assert_allclose(np.asarray(frd.frdata).ravel(), P)


@pytest.mark.parametrize("text, match", [
    ("omega_rad_s,re,im\n1,1,0\n2,x,0\n3,1,0\n4,1,0\n", r"line 3, column 're': not a number"),
    ("omega_rad_s,re,im\n1,1,0\n2,nan,0\n3,1,0\n4,1,0\n", r"line 3, column 're': 'nan' is not finite"),
    ("omega_rad_s,re,im\n1,1,0\n3,1,0\n2,1,0\n4,1,0\n", r"line 4, column 'omega_rad_s': unsorted"),
    ("omega_rad_s,re,im\n1,1,0\n2,1,0\n2,1,0\n4,1,0\n", r"line 4, column 'omega_rad_s': duplicate"),
    # quoted in the file's own unit (it used to quote rad/s for a file in Hz)
    ("freq_hz,re,im\n100,1,0\n300,1,0\n200,1,0\n400,1,0\n",
     r"line 4, column 'freq_hz': unsorted frequency \(200 Hz after 300 Hz"),
    ("freq_hz,re,im\n100,1,0\n200,1,0\n200,1,0\n400,1,0\n",
     r"line 4, column 'freq_hz': duplicate frequency \(200 Hz after 200 Hz"),
    ("omega_rad_s,re,im\n1,1,0\n3,1,0\n2,1,0\n4,1,0\n", r"\(2 rad/s after 3 rad/s"),
    ("freq_hz,re,im\n-1,1,0\n2,1,0\n3,1,0\n4,1,0\n", r"line 2, column 'freq_hz': negative frequency"),
    ("omega_rad_s,re,im\n0,1,0\n2,1,0\n3,1,0\n4,1,0\n", r"line 2, column 'omega_rad_s': zero frequency"),
    ("omega_rad_s,re,im\n1,1,0\n2,1,0\n3,1,0\n", rf"3 data row\(s\), a frequency response needs at least {MIN_FRD_POINTS}"),
    ("re,im\n1,0\n2,0\n3,0\n4,0\n", r"line 1: missing column: one of 'freq_hz', 'omega_rad_s'"),
    ("omega_rad_s,freq_hz,re,im\n1,1,1,0\n2,2,1,0\n3,3,1,0\n4,4,1,0\n", "alternatives"),
    ("omega_rad_s,re\n1,1\n2,1\n3,1\n4,1\n", r"missing column 'im'"),
    ("omega_rad_s,mag\n1,1\n2,1\n3,1\n4,1\n", r"missing column 'phase_deg'"),
    ("omega_rad_s,mag,phase_deg\n1,1,0\n2,-1,0\n3,1,0\n4,1,0\n", r"line 3, column 'mag': the magnitude must be > 0"),
    ("omega_rad_s,re,im\n1,1,0\n2,0,0\n3,1,0\n4,1,0\n", r"line 3: the response is zero"),
    ("omega_rad_s,re,im\n1,1,0\n2,,0\n3,1,0\n4,1,0\n", r"line 3, column 're': empty cell"),
    ("omega_rad_s,re,im\n1,1\n2,1,0\n3,1,0\n4,1,0\n", r"line 2, column 'im': empty cell"),
    ("# only a comment\n", "no header row"),
])
def test_frd_malformed_names_file_line_column(tmp_path, text, match):
    p = _write(tmp_path, "bad.csv", text)
    with pytest.raises(MeasuredDataError, match=match) as exc:
        load_frd(p)
    msg = str(exc.value)
    assert "\n" not in msg and str(p) in msg
    assert isinstance(exc.value, ValueError)


def test_missing_file(tmp_path):
    with pytest.raises(MeasuredDataError, match="cannot read the file"):
        load_frd(tmp_path / "nope.csv")


def test_measured_frd_checks_arrays():
    with pytest.raises(MeasuredDataError, match="strictly increasing"):
        MeasuredFRD(omega=[1, 3, 2, 4], response=[1, 1, 1, 1])
    with pytest.raises(ValueError, match="same length"):
        MeasuredFRD(omega=[1, 2, 3, 4], response=[1, 1, 1])


def test_step_file(tmp_path):
    t = np.arange(10) * 1e-6
    u = np.where(t >= 2e-6, 0.5, 0.0)
    y = 0.1 * t
    text = "t,u,y\n" + "\n".join(f"{a:.17g},{b:.17g},{c:.17g}" for a, b, c in zip(t, u, y))
    s = load_step(_write(tmp_path, "s.csv", text))
    np.testing.assert_array_equal(s.t, t)
    np.testing.assert_array_equal(s.u, u)
    assert s.rows == 10
    # t[5] (line 7: after the header) replaced by t[4], then by t[3]
    dup = text.replace(f"\n{t[5]:.17g},", f"\n{t[4]:.17g},", 1)
    with pytest.raises(MeasuredDataError, match=r"line 7, column 't': duplicate time"):
        load_step(_write(tmp_path, "b.csv", dup))
    back = text.replace(f"\n{t[5]:.17g},", f"\n{t[3]:.17g},", 1)
    with pytest.raises(MeasuredDataError, match=r"line 7, column 't': unsorted time"):
        load_step(_write(tmp_path, "b2.csv", back))
    with pytest.raises(MeasuredDataError, match="missing column 'u'"):
        load_step(_write(tmp_path, "c.csv", "t,y\n" + "\n".join(f"{a},{c}" for a, c in zip(t, y))))
    with pytest.raises(MeasuredDataError, match="a step response needs at least 8"):
        load_step(_write(tmp_path, "d.csv", "t,u,y\n0,0,0\n1,1,0\n"))


def _forc_text(d, f, skip=None):
    rows = []
    n = d.size - 1
    for i in range(n):
        for j in range(i + 1, -1, -1):
            if skip == (i, j):
                continue
            rows.append(f"{d[i + 1]:.17g},{d[j]:.17g},{f[i, j]:.17g}")
    return "alpha,beta,y\n" + "\n".join(rows)


def test_forc_round_trip_matches_forc_data(tmp_path):
    from sim.hysteresis import PreisachModel, measure_forc

    model = PreisachModel.gaussian(n=6, s_center=0.2)
    forc = measure_forc(model)
    d = forc.descent_inputs
    m = load_forc(_write(tmp_path, "f.csv", _forc_text(d, forc.outputs)))
    np.testing.assert_allclose(m.inputs, d)
    np.testing.assert_allclose(m.outputs, forc.outputs, equal_nan=True)
    np.testing.assert_allclose(m.thresholds, model.thresholds, rtol=0, atol=1e-12)
    assert m.rows == sum(i + 2 for i in range(6))
    # the identification of the loaded curves gives the model back
    back = PreisachModel.from_forc(m.forc_data())
    np.testing.assert_allclose(back.weights, model.weights, atol=1e-12)


def test_forc_malformed(tmp_path):
    d = np.linspace(-1, 1, 5)
    f = np.zeros((4, 5))
    with pytest.raises(MeasuredDataError, match=r"reversing at alpha = 0\.5 has no point at beta = -0\.5"):
        load_forc(_write(tmp_path, "a.csv", _forc_text(d, f, skip=(2, 1))))
    with pytest.raises(MeasuredDataError, match=r"line 2, column 'beta': beta = 0\.5 lies above"):
        load_forc(_write(tmp_path, "b.csv", "alpha,beta,y\n0,0.5,0\n" + _forc_text(d, f)[13:]))
    with pytest.raises(MeasuredDataError, match="repeats line"):
        load_forc(_write(tmp_path, "c.csv", _forc_text(d, f) + f"\n{d[1]:.17g},{d[0]:.17g},0"))
    with pytest.raises(MeasuredDataError, match=r"column 'alpha': reversal input 0\.3"):
        load_forc(_write(tmp_path, "e.csv", _forc_text(d, f) + "\n0.3,-1.0,0"))
    with pytest.raises(MeasuredDataError, match="at least two curves"):
        load_forc(_write(tmp_path, "g.csv", "alpha,beta,y\n0,0,0\n0,-1,0\n"))
    with pytest.raises(MeasuredDataError, match="at least 2 reversal inputs"):
        ForcMeasurement(inputs=[0.0, 1.0], outputs=np.zeros((1, 2)))


def test_scenario_file(tmp_path):
    t = np.arange(20) * 1e-6
    r = np.sin(t * 1e5)
    text = "t,r,d_in\n" + "\n".join(f"{a:.17g},{b:.17g},0.1" for a, b in zip(t, r))
    s = load_scenario_file(_write(tmp_path, "s.csv", text))
    assert s.rows == 20 and s.dt == pytest.approx(1e-6) and s.d_out is None
    np.testing.assert_allclose(s.d_in, 0.1)
    gap = "t,r\n" + "\n".join(f"{a:.17g},{b:.17g}" for k, (a, b) in enumerate(zip(t, r)) if k != 7)
    # row 7 left out: the step into row 8 (line 9 of the file) is the gap
    with pytest.raises(MeasuredDataError, match=r"line 9, column 't': gap in the time column"):
        load_scenario_file(_write(tmp_path, "g.csv", gap))
    with pytest.raises(MeasuredDataError, match="missing column 'r'"):
        load_scenario_file(_write(tmp_path, "m.csv", "t,x\n0,1\n1,2\n"))


# --- what is read at all: regular files, sizes, plain numbers, physical ranges ----------------
@pytest.mark.parametrize("cell, ok", [
    ("1", True), ("-2.5", True), ("+3.", True), (".5e-3", True), ("1E+7", True),
    ("1_000", False), ("0x10", False), ("1e", False), ("\u0661\u0662", False), ("1,5", None),
    ("nan", "finite"), ("-inf", "finite"), ("Infinity", "finite"),
])
def test_csv_cells_are_plain_decimal_numbers(tmp_path, cell, ok):
    """float() reads '1_000' and Arabic-Indic digits; a CSV number is ASCII decimal only."""
    if ok is None:  # a comma is a cell separator: the cell is '1' and the row gains a cell
        return
    rows = "".join(f"{f},1,0\n" for f in (2, 3, 4))
    p = _write(tmp_path, "c.csv", f"omega_rad_s,re,im\n1,{cell},0\n{rows}")
    if ok is True:
        assert load_frd(p).response[0] == float(cell)
        return
    with pytest.raises(MeasuredDataError, match="line 2, column 're'") as exc:
        load_frd(p)
    assert ("not finite" if ok == "finite" else "not a number") in str(exc.value)
    assert exc.value.path == str(p)


def test_input_files_are_regular_and_bounded(tmp_path):
    import os

    from adrc_design.inputs import InputFileError, read_input_file

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path, words in ((fifo, "is a FIFO (named pipe)"), (tmp_path, "is a directory"),
                        ("/dev/zero", "is a character device")):
        with pytest.raises(InputFileError, match=re.escape(words)):  # at once: no open to block
            read_input_file(path, max_bytes=10)
    big = _write(tmp_path, "big.csv", "x" * 11)
    with pytest.raises(InputFileError, match="is 11 bytes, more than the 10 bytes"):
        read_input_file(big, max_bytes=10)
    assert read_input_file(big, max_bytes=11) == b"x" * 11
    with pytest.raises(MeasuredDataError, match="is a FIFO"):
        load_frd(fifo)


def test_frequencies_and_times_within_physical_ranges(tmp_path):
    from adrc_design.limits import FREQUENCY_RANGE

    rows = "".join(f"{f},1,0\n" for f in (1e14, 2e14, 3e14))
    p = _write(tmp_path, "hz.csv", f"freq_hz,re,im\n1e-14,1,0\n{rows}")
    lo_hz = FREQUENCY_RANGE[0] / (2 * math.pi)
    with pytest.raises(MeasuredDataError, match=rf"line 2, column 'freq_hz': frequency 1e-14 Hz "
                                                rf"outside {lo_hz:.3g} \.\.\. "):
        load_frd(p)  # quoted in the file's unit
    with pytest.raises(MeasuredDataError, match="outside 1e-12 ... 1e"):
        MeasuredFRD(omega=[1e-13, 1, 2, 3], response=[1, 1, 1, 1])
    from adrc_design.measured import MAX_STEP_SPAN, StepResponse

    t = np.linspace(0.0, 2 * MAX_STEP_SPAN, 10)
    with pytest.raises(MeasuredDataError, match="the times span 2e\\+09 s, more than 1e\\+09 s"):
        StepResponse(t=t, u=np.ones(10), y=t)
