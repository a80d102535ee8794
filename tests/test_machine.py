"""humomo._machine: the CPU description and the bf16 warning."""

from __future__ import annotations

import humomo._machine as machine


def test_bf16_warning_only_without_bf16_instructions(monkeypatch, capsys):
    monkeypatch.setattr(machine, "_cpuinfo", lambda: ("AMD EPYC", {"fma", "avx", "avx2"}))
    assert machine.bf16_is_native() is False
    machine.warn_if_bf16_is_slow()
    err = capsys.readouterr().err
    assert "--bf16" in err and "AVX512-BF16" in err and "fp32" in err
    assert machine.cpu_description().endswith("avx2")
    for flags in ({"avx2", "avx512f", "avx512_bf16"}, {"avx2", "amx_tile", "amx_bf16"}):
        monkeypatch.setattr(machine, "_cpuinfo", lambda f=flags: ("CPU", f))
        assert machine.bf16_is_native() is True
        machine.warn_if_bf16_is_slow()
        assert capsys.readouterr().err == ""
    monkeypatch.setattr(machine, "_cpuinfo", lambda: None)
    assert machine.bf16_is_native() is None
    machine.warn_if_bf16_is_slow()
    assert capsys.readouterr().err == ""
    assert "logical CPUs" in machine.cpu_description()
