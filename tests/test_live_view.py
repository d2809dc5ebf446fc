"""``python -m pyfusion live``, headless (matplotlib's Agg backend): the view
draws the attitude frames of a stream (here written into pyserial's
loop:// port, as a board would send them), the traces hold what was sent,
the 3-D body is the attitude's rotation of the board, and the title names
the filter's flags."""
import numpy as np
import pytest


@pytest.fixture
def agg():
    mpl = pytest.importorskip("matplotlib")
    mpl.use("Agg")
    pytest.importorskip("serial")
    return mpl


def _frames(n, rate=200.0):
    from pyfusion import link, sim
    tr = sim.rotation(n / rate, rate, 60.0)
    q = tr.quat.astype(np.float32)
    data = b""
    for k in range(n):
        payload = (np.array([k * 5000], "<u4").tobytes() + q[k].astype("<f4").tobytes()
                   + bytes((0, 8 if k > n // 2 else 0)))           # at rest in the second half
        data += link.encode(link.MSG_ATTITUDE, k & 0xFF, payload)
    return q, data


def test_live_view_draws_a_stream(agg, tmp_path):
    import serial

    from pyfusion import cli_live, link
    q, data = _frames(300)
    ser = serial.serial_for_url("loop://", timeout=0.05, do_not_open=True)
    ser.buffer_size = 1 << 16            # the whole stream fits in the loop's queue
    ser.open()
    port = link.Port("loop://", serial_port=ser)
    ser.write(data)
    png = tmp_path / "live.png"
    view = cli_live.run(port, frames=300, save=str(png), interactive=False)
    assert view.frames == 300 and png.stat().st_size > 10_000
    # the traces are the stream's roll, pitch and heading
    from pyfusion import heading, quat_to_euler
    e = quat_to_euler(q.astype(np.float64), degrees=True)
    h = heading(q.astype(np.float64), degrees=True)
    np.testing.assert_allclose(view.lines[0].get_ydata(), e[:, 0], atol=1e-9)
    np.testing.assert_allclose(view.lines[1].get_ydata(), e[:, 1], atol=1e-9)
    np.testing.assert_allclose(view.lines[2].get_ydata(), h, atol=1e-9)
    np.testing.assert_allclose(view.lines[0].get_xdata()[-1], 299 * 0.005)
    # the body's nose is the last attitude's body x axis
    nose = np.array(view.nose.get_data_3d())[:, 1]
    want = cli_live._rot(q[-1].astype(np.float64)) @ np.array([4.5, 0.0, 0.0])
    np.testing.assert_allclose(nose, want, atol=1e-9)
    assert "at rest" in view.fig._suptitle.get_text()
    # the stream command it sent came back through the loop and was ignored
    assert port.decoder.crc_errors == 0


def test_live_command_headless(agg, tmp_path, monkeypatch):
    """The command line, on a port that answers nothing: it exits cleanly."""
    from pyfusion import cli_live
    png = tmp_path / "x.png"
    assert cli_live.main(["loop://", "--headless", "--seconds", "0.3", "--save", str(png)]) == 1
    assert png.exists()
