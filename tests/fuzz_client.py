"""The fuzzers of bench/ (fuzz_fmi.py, fuzz_fmi3.py) as a long-lived child process each: campaigns go
one after another to the same interpreter (``--serve``), so the suite pays its start (Python, hypothesis,
FMPy: about 0.5 s) once per worker instead of once per FMU and interface. A campaign still runs outside
the test process: a crash, or a hang that the fuzzer's own bound ends, is that campaign's failure, and
the next one gets a new process."""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import tempfile
import threading
from pathlib import Path


class Fuzzer:
    def __init__(self, script: Path):
        self.script = script
        self.proc = None

    def _start(self):
        self.stderr = tempfile.TemporaryFile(mode="w+b")
        self.proc = subprocess.Popen([sys.executable, str(self.script), "--serve"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=self.stderr, text=True, bufsize=1)
        self.lines = queue.Queue()
        threading.Thread(target=self._read, args=(self.proc.stdout, self.lines), daemon=True).start()

    @staticmethod
    def _read(stream, lines):
        for line in stream:
            lines.put(line)
        lines.put(None)  # the process ended

    def run(self, fmu: Path, kind: str, examples: int, hang_seconds: float, timeout: float):
        """(exit code, summary, stderr) of one campaign, as a run of the script on its own gives them:
        exit code 0 with no failure, 1 with one, the process's exit code when it died (summary None)."""
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        start = os.fstat(self.stderr.fileno()).st_size
        request = [str(fmu), "--kind", kind, "--examples", str(examples), "--hang-seconds", str(hang_seconds)]
        try:
            self.proc.stdin.write(json.dumps(request) + "\n")
            self.proc.stdin.flush()
        except OSError:
            pass  # it died just now: its exit code below says how
        summary = None
        while summary is None:
            try:
                line = self.lines.get(timeout=timeout)
            except queue.Empty:
                self.proc.kill()  # past the fuzzer's own hang bound: it could not even end itself
                line = None
            if line is None:
                code = self.proc.wait()
                return code, None, self._stderr(start)
            if line.startswith("summary: "):
                summary = json.loads(line[len("summary: "):])
        return (1 if summary["failure"] else 0), summary, self._stderr(start)

    def _stderr(self, start: int) -> str:
        self.stderr.seek(start)
        return self.stderr.read().decode(errors="replace")

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
