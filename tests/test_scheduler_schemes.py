"""Issue 40: a ``--scheduler`` of a scheme Dask cannot connect by here (``ucx://`` without UCX-Py,
``tls://`` and ``wss://`` without Dask's TLS settings) was a TypeError traceback from
``dask.distributed.Client``; now it is one line, exit 2, before anything is rendered or
written (csgcheck/harness/engine/cluster.py ``check_scheduler``: Dask's own registry and
security settings decide)."""

from __future__ import annotations

import pytest

from csgcheck.harness.cli import main


@pytest.mark.parametrize(
    ("address", "expected"),
    [
        ("ucx://10.0.0.5:8786", "Dask cannot connect by ucx:// here"),
        ("tls://localhost:8786", "a tls:// scheduler needs Dask's TLS settings"),
        ("wss://localhost:8786", "a wss:// scheduler needs Dask's TLS settings"),
    ],
)
@pytest.mark.parametrize("command", ["report", "fuzz"])
def test_a_scheduler_dask_cannot_connect_to_is_one_line(tmp_path, monkeypatch, capsys, address, expected, command):
    for name in ("CA_FILE", "CLIENT__CERT", "CLIENT__KEY"):
        monkeypatch.delenv(f"DASK_DISTRIBUTED__COMM__TLS__{name}", raising=False)
    out = tmp_path / "out"
    args = ["report", "goruntu2", "--renderers", "ref", "--size", "40x25"] if command == "report" else ["fuzz"]
    args += ["--count", "1"] if command == "fuzz" else []
    code = main([*args, "-o", str(out), "--scheduler", address])
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert f"--scheduler {address}: {expected}" in err
    assert not out.exists()
