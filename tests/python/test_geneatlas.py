"""The Python module against the CLI on the small demo database (CTest fixture demo_database):
the same per-region table as `geneatlas export`, the same rankings as `geneatlas query`, counts
equal to an independent decoding of the stored blobs (docs/store.md), the same fit and analysis
as `geneatlas fit` / `analyze`, the CLI's messages as exceptions, and the GIL released while a
query, fit or analysis runs."""
import csv
import json
import math
import os
import sqlite3
import subprocess
import sys
import threading
import time
import zlib

import numpy as np
import pytest

import geneatlas

EXE = os.environ["GENEATLAS_EXE"]
DEMO_DB = os.environ["GENEATLAS_DEMO_DB"]
SECTION = 6


@pytest.fixture(scope="module")
def db():
    if not os.path.exists(DEMO_DB):
        pytest.skip(f"{DEMO_DB} is missing (CTest fixture demo_database)")
    return geneatlas.open(DEMO_DB)


def cli(*args):
    return subprocess.run([EXE, *args], capture_output=True, text=True)


def cli_error(*args):
    """The message `geneatlas` prints for a geneatlas::Error."""
    done = cli(*args)
    assert done.returncode == 1, done
    prefix = "geneatlas: error: "
    assert done.stderr.startswith(prefix), done.stderr
    return done.stderr[len(prefix):].strip()


def genes_at(db, section):
    return sorted({r["gene"] for r in db.table(section=section)})


def test_open_lists_sections_genes_and_images_as_stored(db):
    with sqlite3.connect(f"file:{DEMO_DB}?mode=ro", uri=True) as sql:
        sections = [r[0] for r in sql.execute("SELECT number FROM sections ORDER BY number")]
        genes = sorted(r[0] for r in sql.execute("SELECT name FROM genes"))
        images = sql.execute("SELECT id, path, status FROM images ORDER BY id").fetchall()
    assert [s["number"] for s in db.sections()] == sections
    assert SECTION in sections
    assert sorted(g["name"] for g in db.genes()) == genes
    assert [(i["id"], i["path"], i["status"]) for i in db.images()] == images
    section6 = next(s for s in db.sections() if s["number"] == SECTION)
    assert section6["level0_quads"] == len(db.atlas(SECTION).quads)


def read_csv(path):
    with open(path, newline="") as f:
        reader = csv.reader(f)
        return next(reader), list(reader)


@pytest.mark.parametrize("options", [[], ["--section", "6", "--level", "4", "--quads", "2"]])
def test_table_is_the_cli_export(db, tmp_path, options):
    out = tmp_path / "table.csv"
    done = cli("export", "--db", DEMO_DB, *options, "--out", str(out))
    assert done.returncode == 0, done.stderr
    header, rows = read_csv(out)
    kwargs = {"section": 6, "level": 4, "quads": 2} if options else {}
    table = db.table(**kwargs)
    assert list(table.dtype.names) == header
    assert len(table) == len(rows) > 0
    for record, row in zip(table, rows):
        for name, text in zip(header, row):
            value = record[name]
            if isinstance(value, str):
                assert value == text, name
            elif text == "":  # absent: -1 (quad_level, quad) or NaN (fit error) in numpy
                assert value == -1 or math.isnan(value), name
            elif isinstance(value, np.floating):
                assert value == float(text), name  # the CSV writes every double exactly
            else:
                assert value == int(text), name
    if options:
        assert set(table["quad_level"]) == {-1, 2}


def test_table_reads_as_records_and_dataframe(db):
    table = db.table(section=SECTION, genes=genes_at(db, SECTION)[0])
    assert len(set(table["region"])) == len(table)
    first = table[0]
    assert first["high_cells"] + first["medium_cells"] + first["low_cells"] >= 0
    pandas = pytest.importorskip("pandas")
    frame = pandas.DataFrame(table)
    assert list(frame.columns) == list(table.dtype.names)
    assert frame["gene"].iloc[0] == table["gene"][0]
    assert frame["fitted_area_mm2"].sum() == pytest.approx(table["fitted_area_mm2"].sum())


def decode_counts(blob):
    """docs/store.md's count encoding, decoded independently of the store's C++."""
    assert blob[0] == 1
    pos = 5

    def varint(data, at):
        value = shift = 0
        while True:
            byte = data[at]
            at += 1
            value |= (byte & 0x7F) << shift
            shift += 7
            if byte < 0x80:
                return value, at

    _, pos = varint(blob, pos)  # level
    quads, pos = varint(blob, pos)
    per_chunk, pos = varint(blob, pos)
    sizes = []
    for _ in range((quads + per_chunk - 1) // per_chunk):
        size, pos = varint(blob, pos)
        sizes.append(size)
    offset = int.from_bytes(blob[1:5], "little")
    out = np.zeros((quads, 4), np.uint32)
    for chunk, size in enumerate(sizes):
        raw = zlib.decompress(blob[offset:offset + size])
        offset += size
        values, at = [], 0
        while at < len(raw):
            token, at = varint(raw, at)
            values.extend([token // 2] if token % 2 == 0 else [0] * ((token + 1) // 2))
        n = min(per_chunk, quads - chunk * per_chunk)
        out[chunk * per_chunk:chunk * per_chunk + n] = np.array(values, np.uint32).reshape(4, n).T
    return out


def test_counts_are_what_the_store_holds(db):
    table = db.table(section=SECTION)
    with sqlite3.connect(f"file:{DEMO_DB}?mode=ro", uri=True) as sql:
        for gene in genes_at(db, SECTION)[:2]:
            image = int(table[table["gene"] == gene]["image_id"][0])
            for level in (5, 3, 0):
                blob, = sql.execute("SELECT data FROM counts WHERE image_id = ? AND level = ?",
                                    (image, level)).fetchone()
                counts = db.counts(gene, SECTION, level=level)
                assert counts.shape == (len(db.atlas(SECTION).quads) * 4 ** level, 4)
                assert counts.dtype == np.uint32
                np.testing.assert_array_equal(counts, decode_counts(blob))
            rows = table[table["gene"] == gene]
            np.testing.assert_array_equal(
                counts.sum(axis=0),
                [rows[c].sum() for c in ("high_cells", "medium_cells", "low_cells", "none_cells")])


def cli_query(*args):
    done = cli("query", "--db", DEMO_DB, "--section", str(SECTION), "--json", *args)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)["results"]


def test_query_ranks_as_the_cli(db, tmp_path):
    gene = genes_at(db, SECTION)[0]
    region_file = tmp_path / "region.json"
    region = {"level": 2, "quads": [0, 1, 2, 3, 4, 5, 6, 7]}
    region_file.write_text(json.dumps(region))
    target_file = tmp_path / "target.json"
    target = {"level": 2, "quads": [[0, "high"], [1, "medium"]], "background": "none"}
    target_file.write_text(json.dumps(target))
    cases = [
        (["--region", "thalamus"], dict(region="thalamus")),
        (["--region", "Isocortex", "--region", "CB", "--norm", "chi2", "--target", f"gene:{gene}", "--top", "3"],
         dict(region=["Isocortex", "CB"], norm="chi2", target=f"gene:{gene}", top=3)),
        (["--region", "TH", "--target", "none", "--level", "3", "--exhaustive"],
         dict(region="TH", target="none", level=3, exhaustive=True)),
        (["--paint", str(region_file), "--target", f"paint:{target_file}"],
         dict(paint=str(region_file), target=f"paint:{target_file}")),
    ]
    for args, kwargs in cases:
        expected = cli_query(*args)
        assert expected and db.query(SECTION, **kwargs) == expected, args
    # The paint files' JSON objects as dicts give the same answer.
    assert db.query(SECTION, paint=region, target=target) == cli_query(
        "--paint", str(region_file), "--target", f"paint:{target_file}")


def test_errors_raise_with_the_cli_messages(db, tmp_path):
    cases = [
        (lambda: db.query(SECTION, region="nowhere"), ["query", "--db", DEMO_DB, "--section", "6", "--region", "nowhere"]),
        (lambda: db.query(SECTION, region="TH", target="gene:nope"),
         ["query", "--db", DEMO_DB, "--section", "6", "--region", "TH", "--target", "gene:nope"]),
        (lambda: db.query(SECTION, region="TH", top=0), ["query", "--db", DEMO_DB, "--section", "6", "--region", "TH", "--top", "0"]),
        (lambda: db.query(99, region="TH"), ["query", "--db", DEMO_DB, "--section", "99", "--region", "TH"]),
        (lambda: db.query(SECTION), ["query", "--db", DEMO_DB, "--section", "6"]),
        (lambda: db.table(genes=["nosuchgene"]), ["export", "--db", DEMO_DB, "--genes", "nosuchgene", "--out", str(tmp_path / "x.csv")]),
        (lambda: db.table(section=5, genes=genes_at(db, SECTION)[0]),
         ["export", "--db", DEMO_DB, "--section", "5", "--genes", genes_at(db, SECTION)[0], "--out", str(tmp_path / "x.csv")]),
        (lambda: db.table(level=2, quads=3), ["export", "--db", DEMO_DB, "--level", "2", "--quads", "3", "--out", str(tmp_path / "x.csv")]),
        (lambda: geneatlas.fit(str(tmp_path / "missing.png"), section=6), None),
    ]
    not_a_db = tmp_path / "notes.txt"
    not_a_db.write_text("notes, not a database\n")
    cases.append((lambda: geneatlas.open(str(not_a_db)), ["export", "--db", str(not_a_db), "--out", str(tmp_path / "x.csv")]))
    not_an_image = tmp_path / "notes.png"
    not_an_image.write_text("notes, not an image\n")
    cases.append((lambda: geneatlas.fit(str(not_an_image), section=6), ["fit", str(not_an_image), "--section", "6", "--out", str(tmp_path / "f.json")]))
    cases.append((lambda: geneatlas.analyze(str(not_an_image)), ["analyze", str(not_an_image), "--out-dir", str(tmp_path / "a")]))
    for call, args in cases:
        with pytest.raises(geneatlas.Error) as raised:
            call()
        if args:
            assert str(raised.value) == cli_error(*args), args
        else:
            assert "missing.png" in str(raised.value)
    with pytest.raises(geneatlas.Error, match="no gene 'nope'"):
        db.counts("nope", SECTION)
    with pytest.raises(geneatlas.Error, match="vertices"):
        geneatlas.atlas(SECTION).positions(np.zeros((3, 2)), 1)
    assert issubclass(geneatlas.Error, RuntimeError)


def runs_while_held(call, tries=200):
    """Whether another Python thread ran while `call` was inside C++. With a switch interval
    of 100 s the interpreter never takes the GIL from a thread on its own, so the other
    thread only advances when the caller's C++ code releases it."""
    counter = [0]
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            counter[0] += 1
            if counter[0] % 1000 == 0:
                time.sleep(0)  # lets the caller back in after its call

    old = sys.getswitchinterval()
    sys.setswitchinterval(100)
    thread = threading.Thread(target=spin)
    thread.start()
    try:
        for _ in range(tries):
            before = counter[0]
            call()
            if counter[0] > before:
                return True
        return False
    finally:
        stop.set()
        thread.join()
        sys.setswitchinterval(old)


def test_query_runs_concurrently_with_another_python_thread(db):
    assert runs_while_held(lambda: db.query(SECTION, region="Isocortex", norm="chi2", exhaustive=True))


def demo_image(db):
    path = next(i["path"] for i in db.images(section=SECTION) if i["status"] == "ok")
    return path if os.path.isabs(path) else os.path.join(os.path.dirname(DEMO_DB), path)


def without_timings(value):
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items() if k not in ("timings_ms", "seconds", "file")}
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def test_fit_and_analyze_are_the_cli_s_and_release_the_gil(db, tmp_path):
    image = demo_image(db)
    fit_file = tmp_path / "fit.json"
    done = cli("fit", image, "--section", "6", "--out", str(fit_file))
    assert done.returncode == 0, done.stderr
    results = []
    assert runs_while_held(lambda: results.append(geneatlas.fit(image, section=6)), tries=1)
    fit = results[0]
    expected = json.loads(fit_file.read_text())
    assert fit["image"]["file"] == image
    assert without_timings(fit) == without_timings(expected)
    assert np.asarray(fit["vertices"]).shape == db.atlas(SECTION).vertices.shape

    out_dir = tmp_path / "analysis"
    done = cli("analyze", image, "--out-dir", str(out_dir))
    assert done.returncode == 0, done.stderr
    results = []
    assert runs_while_held(lambda: results.append(geneatlas.analyze(image)), tries=1)
    analysis = results[0]
    assert without_timings(analysis["summary"]) == without_timings(json.loads((out_dir / "summary.json").read_text()))
    with open(out_dir / "cells.csv", newline="") as f:
        cells = list(csv.DictReader(f))
    assert len(analysis["cells"]) == len(cells) > 0
    for axis in ("x", "y"):  # cells.csv has two decimals
        np.testing.assert_allclose(analysis["cells"][axis], [float(c[axis]) for c in cells], rtol=0, atol=0.0051)
    assert list(analysis["cells"]["level"]) == [c["level"] for c in cells]
    assert list(analysis["cells"]["estimated"]) == [c["estimated"] == "1" for c in cells]
    assert analysis["boundary"].shape == analysis["normals"].shape


def test_atlas_arrays_and_level_k_meshes(db):
    atlas = geneatlas.atlas(SECTION)
    stored = db.atlas(SECTION)
    np.testing.assert_array_equal(atlas.vertices, stored.vertices)
    np.testing.assert_array_equal(atlas.quads, stored.quads)
    assert atlas.vertices.shape[1] == 2 and atlas.quads.shape[1] == 4
    assert {r["id"] for r in atlas.regions} >= set(atlas.quad_regions)
    for level in (0, 2):
        mesh = atlas.mesh(level)
        assert mesh["quads"].shape == (len(atlas.quads) * 4 ** level, 4)
        # quad-tree order: each level-0 quad's 4^level descendants are contiguous
        np.testing.assert_array_equal(mesh["quad_regions"], np.repeat(atlas.quad_regions, 4 ** level))
        np.testing.assert_allclose(mesh["vertices"], atlas.positions(atlas.vertices, level))
        # level-0 vertex ids are kept at every level
        np.testing.assert_allclose(mesh["vertices"][atlas.crease_vertices], atlas.vertices[atlas.crease_vertices])
        corners = mesh["vertices"][mesh["quads"]]
        x, y = corners[..., 0], corners[..., 1]
        area = 0.5 * (x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y).sum(axis=1)
        assert (area > 0).all()  # counter-clockwise in the atlas frame (y up)
    assert SECTION in geneatlas.atlas_sections()
