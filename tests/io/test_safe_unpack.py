"""The one unpacker (``qsslap.io.archive``): hostile entries refused with nothing written outside the target and
nothing left behind, the caps counted on the bytes actually inflated, XML with a document type refused."""

from __future__ import annotations

import os
import warnings
import zipfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qsslap.io import archive
from qsslap_vehicle.errors import InputError
from tests.helpers import examples

pytest.importorskip("fmpy")  # tests.cosim.hostile makes stand-in FMUs with fmpy's platform name

from tests.cosim import hostile  # noqa: E402

SMALL = archive.Limits(archive_bytes=1 * archive.MiB, total_bytes=256 * 1024, entries=20, ratio=50.0,
                       ratio_slack_bytes=64 * 1024)


def _tree(folder: Path) -> set:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*")}


def _refused(tmp_path, entries, limits=archive.FMU_LIMITS, match=None):
    """Unpack a zip of ``entries`` into tmp_path/box/target: refused, and the box holds what it held before."""
    box = tmp_path / "box"
    box.mkdir()
    src = hostile.write_zip(tmp_path / "hostile.zip", entries)
    before = _tree(tmp_path)
    with pytest.raises(InputError, match=match) as err:
        archive.unpack(src, box / "target", limits)
    assert str(src) in str(err.value)
    assert _tree(tmp_path) == before  # nothing written anywhere (not in the box, not beside it)
    return err.value


@pytest.mark.parametrize("name", ["../evil.txt", "a/../../evil.txt", "/tmp/evil.txt", "C:/evil.txt", "a\\..\\evil",
                                  "..", "a/b/../../../evil.txt"])
def test_an_entry_that_would_leave_the_target_is_refused(tmp_path, name):
    err = _refused(tmp_path, [("ok.txt", b"fine"), (name, b"evil")], match="entry name refused")
    assert err.field is not None


@pytest.mark.parametrize("entry", [hostile.link_entry("lib.so"), hostile.device_entry("dev"),
                                   hostile.link_entry("resources/x", "../../../../etc")])
def test_link_and_device_entries_are_refused(tmp_path, entry):
    _refused(tmp_path, [("ok.txt", b"fine"), entry], match="symbolic link|device")


def test_a_zip_bomb_is_refused_by_its_ratio_after_about_a_mebibyte(tmp_path):
    info, data = hostile.bomb_entry(mib=8)
    src = hostile.write_zip(tmp_path / "bomb.zip", [(info, data)])
    assert os.path.getsize(src) < 64 * 1024  # a few kB that inflate to 8 MiB
    _refused(tmp_path, [(info, data)], match="inflates more than 200 times")


def test_the_total_cap_counts_the_bytes_written(tmp_path):
    stored = [(zipfile.ZipInfo(f"f{i}.bin"), os.urandom(100 * 1024)) for i in range(4)]  # 400 kB, incompressible
    _refused(tmp_path, stored, SMALL, match="unpacks to more than 262,144 bytes")


def test_an_entry_that_inflates_past_its_declared_size_is_refused(tmp_path):
    src = hostile.write_zip(tmp_path / "lie.zip", [("a.bin", bytes(200_000))])
    hostile.lie_about_size(src, "a.bin", 10)
    with zipfile.ZipFile(src) as z:
        assert z.getinfo("a.bin").file_size == 10  # what the archive declares
    (tmp_path / "box").mkdir()
    with pytest.raises(InputError, match="inflates past its declared 10 bytes"):
        archive.unpack(src, tmp_path / "box" / "t", archive.FMU_LIMITS)
    assert _tree(tmp_path / "box") == set()


def test_entry_count_archive_size_and_duplicates(tmp_path):
    many = [(f"f{i}", b"x") for i in range(21)]
    _refused(tmp_path, many, SMALL, match="21 entries, more than the 20")
    (tmp_path / "box").rmdir()
    big = hostile.write_zip(tmp_path / "big.zip", [(zipfile.ZipInfo("r.bin"), os.urandom(2 * archive.MiB))])
    with pytest.raises(InputError, match="more than the 1,048,576 an archive may have"):
        archive.unpack(big, tmp_path / "t", SMALL)
    (tmp_path / "big.zip").unlink()
    (tmp_path / "hostile.zip").unlink()
    _refused(tmp_path, [("a/b.txt", b"1"), ("a//./b.txt", b"2")], match="same path as another entry")


def test_not_a_zip_and_not_a_file(tmp_path):
    (tmp_path / "x.fmu").write_text("not a zip")
    with pytest.raises(InputError, match="not a readable zip"):
        archive.unpack(tmp_path / "x.fmu", tmp_path / "t", archive.FMU_LIMITS)
    with pytest.raises(InputError, match="not a regular file"):
        archive.unpack(tmp_path, tmp_path / "t", archive.FMU_LIMITS)
    assert _tree(tmp_path) == {"x.fmu"}


def test_a_good_archive_unpacks_whole_and_a_failure_half_way_leaves_nothing(tmp_path):
    entries = [("modelDescription.xml", b"<a/>"), ("resources/", b""), ("resources/data.csv", b"1,2\n" * 1000),
               ("a/./b//c.txt", b"c")]
    src = hostile.write_zip(tmp_path / "good.zip", entries)
    out = archive.unpack(src, tmp_path / "good", archive.FMU_LIMITS)
    assert _tree(out) == {"modelDescription.xml", "resources", "resources/data.csv", "a", "a/b", "a/b/c.txt"}
    assert (out / "resources" / "data.csv").read_bytes() == b"1,2\n" * 1000
    assert archive.scan(src, archive.FMU_LIMITS) == ["modelDescription.xml", "resources/data.csv", "a/b/c.txt"]
    with pytest.raises(FileExistsError):  # a target that exists is never written into
        archive.unpack(src, out, archive.FMU_LIMITS)
    # the bomb is the last entry: the files before it were written, then all removed
    _refused(tmp_path, entries + [hostile.bomb_entry(mib=8)], match="inflates more than")


HOSTILE_XML = {
    "internal entity": b'<?xml version="1.0"?><!DOCTYPE a [<!ENTITY x "y">]><a>&x;</a>',
    "entity bomb": (b'<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol">'
                    + b"".join(f'<!ENTITY lol{i} "{("&lol" + str(i - 1) + ";") * 10 if i > 1 else "&lol;" * 10}">'
                               .encode() for i in range(1, 10))
                    + b"]><lolz>&lol9;</lolz>"),
    "external entity (XXE)": b'<?xml version="1.0"?><!DOCTYPE a [<!ENTITY x SYSTEM "file:///etc/passwd">]><a>&x;</a>',
    "external DTD": b'<?xml version="1.0"?><!DOCTYPE a SYSTEM "http://example.invalid/a.dtd"><a/>',
    "UTF-16 DOCTYPE": '<?xml version="1.0" encoding="UTF-16"?><!DOCTYPE a [<!ENTITY x "y">]><a>&x;</a>'
                      .encode("utf-16"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE_XML))
def test_xml_with_a_document_type_is_refused(case):
    with pytest.raises(InputError, match="document type declaration") as err:
        archive.parse_xml(HOSTILE_XML[case], "x.fmu", "modelDescription.xml")
    assert str(err.value).startswith("x.fmu: modelDescription.xml: ")


@pytest.mark.parametrize("data", [b"", b"not xml", b"<a><b></a>", b"<a>&undefined;</a>", b"\xff\xfe\x00"])
def test_xml_that_is_not_well_formed_is_an_input_error(data):
    with pytest.raises(InputError, match="x.ssp: SystemStructure.ssd: is not valid XML"):
        archive.parse_xml(data, "x.ssp", "SystemStructure.ssd")


_PART = st.sampled_from(["..", ".", "", "a", "b", "C:", "/", "\\", "..\\..", "resources", "\u00e9", " "])


@settings(max_examples=examples(200), deadline=None)
@given(st.lists(st.lists(_PART, min_size=1, max_size=5).map("/".join), min_size=1, max_size=6))
def test_fuzzed_entry_names_stay_inside_or_are_refused(tmp_path_factory, names):
    tmp = tmp_path_factory.mktemp("fuzz")
    (tmp / "box").mkdir()
    src = tmp / "f.zip"
    with warnings.catch_warnings(), zipfile.ZipFile(src, "w") as z:
        warnings.simplefilter("ignore")  # zipfile's warning of a duplicate name: the unpacker refuses those
        for i, name in enumerate(names):
            z.writestr(zipfile.ZipInfo(name or "x"), f"{i}".encode())
    try:
        out = archive.unpack(src, tmp / "box" / "t", SMALL)
    except InputError:
        assert _tree(tmp / "box") == set()
    else:
        assert all(p.resolve().is_relative_to(out.resolve()) for p in out.rglob("*"))
    assert _tree(tmp) - {"f.zip"} <= {"box"} | {f"box/{p}" for p in _tree(tmp / "box")}
    assert all(p.is_relative_to(tmp / "box") or p == src for p in tmp.rglob("*") if p != tmp / "box")



def test_a_zip_bomb_is_refused_after_at_most_two_mebibytes_inflated(tmp_path, monkeypatch):
    src = hostile.write_zip(tmp_path / "bomb.zip", [hostile.bomb_entry(mib=64)])
    inflated = [0]
    stream = archive._stream

    def counting(*args, **kw):
        for chunk in stream(*args, **kw):
            inflated[0] += len(chunk)
            yield chunk

    monkeypatch.setattr(archive, "_stream", counting)
    with pytest.raises(InputError, match="inflates more than 200 times"):
        archive.unpack(src, tmp_path / "t", archive.FMU_LIMITS)
    assert 1 * archive.MiB < inflated[0] <= 2 * archive.MiB  # the slack, then the ratio of what was inflated
    assert _tree(tmp_path) == {"bomb.zip"}
