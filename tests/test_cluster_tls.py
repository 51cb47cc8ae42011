"""`cosim sweep` on a TLS cluster: a `dask scheduler --protocol tls` and a `dask worker` on
127.0.0.1 with certificates made here (the `cryptography` package: a CA, the nodes' certificate,
and a second CA nobody trusts). Through --scheduler-file with the --tls-* shortcut the results
equal a local sweep's bit for bit; without certificates, with certificates of the wrong CA, at an
address nobody answers and on a scheduler without workers the command is one line naming the
address and the cause, exit 2, and no output folder."""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import process_support
import pytest
from fault_fmu import build, system_file

from orchestrator import sweep, sweep_file, sweep_store

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]
SWEEP = '[sweep]\nmode = "list"\n[parameters]\n"f.step_delay" = [0.0, 0.0001, 0.0002, 0.0003]\n'


def _certificates(folder: Path, name: str) -> dict:
    """A CA and one certificate it signed for 127.0.0.1 (server and client use): PEM paths."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.timezone.utc)

    def key():
        return ec.generate_private_key(ec.SECP256R1())

    def write(path, data):
        path.write_bytes(data)
        return path

    ca_key, node_key = key(), key()
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"{name} test CA")])
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
          .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
          .not_valid_after(now + datetime.timedelta(days=1))
          .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
          .sign(ca_key, hashes.SHA256()))
    node = (x509.CertificateBuilder().subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "127.0.0.1")]))
            .issuer_name(ca_name).public_key(node_key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5)).not_valid_after(now + datetime.timedelta(days=1))
            .add_extension(x509.SubjectAlternativeName([x509.IPAddress(ipaddress.ip_address("127.0.0.1")),
                                                        x509.DNSName("localhost")]), critical=False)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .sign(ca_key, hashes.SHA256()))
    pem = serialization.Encoding.PEM
    return {"ca": write(folder / f"{name}-ca.pem", ca.public_bytes(pem)),
            "cert": write(folder / f"{name}-node.pem", node.public_bytes(pem)),
            "key": write(folder / f"{name}-node.key", node_key.private_bytes(
                pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()))}


def _start(args, folder: Path):
    folder.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, HOME=str(folder))
    return subprocess.Popen([str(BIN / args[0]), *map(str, args[1:])], cwd=folder, env=env,
                            stdout=(folder / "log").open("w"), stderr=subprocess.STDOUT, start_new_session=True)


def _scheduler(root: Path, tls: dict, procs: list) -> Path:
    """A TLS scheduler on 127.0.0.1; its scheduler file once it is up."""
    file = root / "scheduler.json"
    procs.append(_start(["dask", "scheduler", "--protocol", "tls", "--host", "127.0.0.1", "--port", "0",
                         "--no-dashboard", "--dashboard-address", "127.0.0.1:0",  # as in test_cluster.py
                         "--tls-ca-file", tls["ca"], "--tls-cert", tls["cert"], "--tls-key", tls["key"],
                         "--scheduler-file", file], root / "scheduler"))
    process_support.scheduler_address(file, procs[-1], root / "scheduler" / "log")  # the scheduler saying it is up
    return file


@pytest.fixture(scope="module")
def tls_cluster(tmp_path_factory):
    root = tmp_path_factory.mktemp("tls")
    tls, other = _certificates(root, "site"), _certificates(root, "other")
    procs = []
    try:
        file = _scheduler(root, tls, procs)
        procs.append(_start(["dask", "worker", "--scheduler-file", file, "--nthreads", "1", "--nworkers", "1",
                             "--no-dashboard", "--dashboard-address", "127.0.0.1:0", "--host", "127.0.0.1",
                             "--tls-ca-file", tls["ca"], "--tls-cert", tls["cert"], "--tls-key", tls["key"]],
                            root / "worker"))
        from distributed import Client
        from distributed.security import Security

        security = Security(tls_ca_file=str(tls["ca"]), tls_client_cert=str(tls["cert"]),
                            tls_client_key=str(tls["key"]), require_encryption=True)
        with Client(json.loads(file.read_text())["address"], security=security, timeout="300s") as client:
            client.wait_for_workers(1, timeout=600)  # a guard: the worker says when it joined
        yield file, tls, other, root
    finally:
        process_support.stop(procs, timeout=60)


@pytest.fixture(scope="module")
def faulty(tmp_path_factory):
    folder = tmp_path_factory.mktemp("faulty")
    system = system_file(folder, build(folder), stop_time=0.1, step_size=0.01)
    (folder / "sweep.toml").write_text(SWEEP)
    return system, folder / "sweep.toml"


def cosim(*args, env=None):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, env=dict(os.environ, **(env or {})), timeout=900)


def _tls_args(tls):
    return ["--tls-ca-file", tls["ca"], "--tls-cert", tls["cert"], "--tls-key", tls["key"]]


def test_a_sweep_through_the_scheduler_file_with_tls_equals_a_local_one_bit_for_bit(tls_cluster, faulty, tmp_path):
    file, tls, _, _ = tls_cluster
    system, plan_file = faulty
    res = cosim("sweep", system, plan_file, "-o", tmp_path / "tls", "--scheduler-file", file, *_tls_args(tls))
    assert res.returncode == 0, res.stderr
    local = sweep.run_sweep(system, sweep_file.read(plan_file), tmp_path / "local", workers=1, progress=False)
    remote = pd.read_parquet(tmp_path / "tls" / "criteria.parquet")
    timing = ["elapsed_s", "simulate_s", "worker"]
    pd.testing.assert_frame_equal(remote.drop(columns=timing), local.drop(columns=timing), check_exact=True)
    pd.testing.assert_frame_equal(sweep_store.read_signals(tmp_path / "tls"), sweep_store.read_signals(tmp_path / "local"),
                                  check_exact=True)


def test_the_tls_shortcut_equals_dasks_own_configuration(tls_cluster, faulty, tmp_path):
    """The client's certificates from DASK_DISTRIBUTED__COMM__TLS__* instead of the --tls-* options."""
    file, tls, _, _ = tls_cluster
    system, plan_file = faulty
    env = {"DASK_DISTRIBUTED__COMM__TLS__CA_FILE": str(tls["ca"]),
           "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": str(tls["cert"]),
           "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": str(tls["key"])}
    res = cosim("sweep", system, plan_file, "-o", tmp_path / "out", "--scheduler-file", file, env=env)
    assert res.returncode == 0, res.stderr
    assert (pd.read_csv(tmp_path / "out" / "criteria.csv")["status"] == "ok").all()


def _refused(res, out: Path, *texts):
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    for text in texts:
        assert text in lines[0], lines
    assert not out.exists()


def test_a_tls_scheduler_without_certificates_is_one_line_naming_it(tls_cluster, faulty, tmp_path):
    file, *_ = tls_cluster
    system, plan_file = faulty
    address = json.loads(file.read_text())["address"]
    res = cosim("sweep", system, plan_file, "-o", tmp_path / "out", "--scheduler-file", file)
    _refused(res, tmp_path / "out", f"cosim: scheduler {address}: a TLS scheduler needs the client's certificates")


def test_certificates_of_another_ca_are_refused_in_one_line(tls_cluster, faulty, tmp_path):
    file, _, other, _ = tls_cluster
    system, plan_file = faulty
    address = json.loads(file.read_text())["address"]
    res = cosim("sweep", system, plan_file, "-o", tmp_path / "out", "--scheduler-file", file, *_tls_args(other),
                env={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "5s"})
    _refused(res, tmp_path / "out", f"cosim: scheduler {address}: ")


def test_an_address_nobody_answers_at_is_one_line(faulty, tmp_path):
    import socket

    with socket.socket() as s:  # a port that was free a moment ago: nothing listens there
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    system, plan_file = faulty
    # the closed port refuses at once; Dask's connect timeout (its documented
    # distributed.comm.timeouts.connect, 30 s by default) only bounds how long it retries
    res = cosim("sweep", system, plan_file, "-o", tmp_path / "out", "--scheduler", f"tcp://127.0.0.1:{port}",
                env={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "0.5s"})
    _refused(res, tmp_path / "out", f"cosim: scheduler tcp://127.0.0.1:{port}: cannot connect")


def test_a_scheduler_without_workers_is_one_line(tls_cluster, faulty, tmp_path):
    _, tls, _, root = tls_cluster
    system, plan_file = faulty
    procs = []
    try:
        file = _scheduler(tmp_path, tls, procs)
        address = json.loads(file.read_text())["address"]
        res = cosim("sweep", system, plan_file, "-o", tmp_path / "out", "--scheduler-file", file, *_tls_args(tls),
                    env={"DASK_COSIM__WORKER_WAIT": "0.5s"})  # cosim.worker-wait, docs/cluster.md; no worker ever comes
    finally:
        process_support.stop(procs, timeout=60)
    _refused(res, tmp_path / "out", f"cosim: scheduler {address}: no worker joined within 0.5 s")
