"""Field file readers: every format gives the same boundary; bad boundaries get one clear error."""

from __future__ import annotations

from pathlib import Path

import pytest

from altar.field.boundary import FieldError, to_local
from altar.field.formats import parse_field
from altar.fieldwork.files import read_field

FIELDS = Path(__file__).parent / "data"
DATA = Path(__file__).parent / "data"
EE = FIELDS / "ee_field_130.wkt"
IOWA = FIELDS / "us_iowa_two_cells.geojson"

SQUARE = [(9.986, 57.0147), (9.9862, 57.0147), (9.9862, 57.0149), (9.986, 57.0149)]
HOLE = [(9.98605, 57.01475), (9.98610, 57.01475), (9.98610, 57.01480), (9.98605, 57.01475)]


def _closed(r: list[tuple[float, float]]) -> list[tuple[float, float]]:
    return r if r[0] == r[-1] else [*r, r[0]]


def _kml(outer: list[tuple[float, float]], holes: list[list[tuple[float, float]]]) -> str:
    def ring(r: list[tuple[float, float]]) -> str:
        pts = " ".join(f"{lon},{lat},0" for lon, lat in r)
        return f"<LinearRing><coordinates>{pts}</coordinates></LinearRing>"

    inner = "".join(f"<innerBoundaryIs>{ring(h)}</innerBoundaryIs>" for h in holes)
    return (
        '<?xml version="1.0"?><kml xmlns="http://www.opengis.net/kml/2.2"><Placemark><Polygon>'
        f"<outerBoundaryIs>{ring(outer)}</outerBoundaryIs>{inner}</Polygon></Placemark></kml>"
    )


def _isoxml(outer: list[tuple[float, float]], obstacle: list[tuple[float, float]]) -> str:
    def lsg(kind: str, r: list[tuple[float, float]]) -> str:
        pts = "".join(f'<PNT A="2" C="{lat}" D="{lon}"/>' for lon, lat in r)
        return f'<LSG A="{kind}">{pts}</LSG>'

    return (
        '<?xml version="1.0" encoding="UTF-8"?><ISO11783_TaskData VersionMajor="4">'
        f'<PFD A="PFD1" C="test"><PLN A="1">{lsg("1", outer)}</PLN>'
        f'<PLN A="6">{lsg("1", obstacle)}</PLN></PFD></ISO11783_TaskData>'
    )


def test_real_parcels_read() -> None:
    ee = to_local(read_field(EE))
    assert len(ee.polygon.interiors) == 3
    assert ee.area_m2 == pytest.approx(19629, rel=1e-3)
    iowa = read_field(IOWA)
    assert len(iowa.parts) == 2
    assert to_local(iowa, 1).area_m2 == pytest.approx(143184, rel=1e-3)


def test_formats_agree() -> None:
    outer, hole = _closed(SQUARE), _closed(HOLE)
    coords = ", ".join(f"{a} {b}" for a, b in outer)
    hcoords = ", ".join(f"{a} {b}" for a, b in hole)
    geo = (
        '{"type":"Polygon","coordinates":['
        + f"{[list(p) for p in outer]},{[list(p) for p in hole]}"
        + "]}"
    )
    texts = {
        "a.geojson": geo,
        "a.kml": _kml(outer, [hole]),
        "a.wkt": f"POLYGON (({coords}), ({hcoords}))",
        "TASKDATA.XML": _isoxml(outer, hole),
    }
    areas = [to_local(parse_field(t, name)).polygon.area for name, t in texts.items()]
    assert all(a == pytest.approx(areas[0], rel=1e-9) for a in areas)
    assert to_local(parse_field(texts["TASKDATA.XML"], "TASKDATA.XML")).polygon.interiors


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("POLYGON ((0 50, 1 50, 1 51, 0 50.5))", "not closed"),
        ("POLYGON ((0 50, 0.001 50.001, 0.001 50, 0 50.001, 0 50))", "self-intersecting"),
        ("POLYGON ((0 85, 1 85, 1 86, 0 85))", "UTM domain"),
        ("LINESTRING (0 0, 1 1)", "POLYGON"),
    ],
)
def test_bad_boundaries(text: str, needle: str) -> None:
    with pytest.raises(FieldError, match=needle):
        to_local(parse_field(text, "bad.wkt"))


def test_unclosed_geojson_and_several_parts() -> None:
    geo = '{"type":"Polygon","coordinates":[[[0,50],[1,50],[1,51]]]}'
    with pytest.raises(FieldError, match="not closed"):
        parse_field(geo, "x.geojson")
    with pytest.raises(FieldError, match="--part"):
        to_local(read_field(IOWA))


def test_files_on_disk_any_format(tmp_path: Path) -> None:
    outer, hole = _closed(SQUARE), _closed(HOLE)
    (tmp_path / "TASKDATA.XML").write_bytes(_isoxml(outer, hole).encode("utf-8"))
    (tmp_path / "f.kml").write_text(_kml(outer, [hole]), encoding="utf-8")
    a = to_local(read_field(tmp_path / "TASKDATA.XML"))
    b = to_local(read_field(tmp_path / "f.kml"))
    assert a.polygon.area == pytest.approx(b.polygon.area, rel=1e-9)
    assert len(a.polygon.interiors) == 1
    with pytest.raises(FieldError, match="cannot read"):
        read_field(tmp_path / "missing.geojson")
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(FieldError, match="not a known field format"):
        read_field(tmp_path / "x.txt")
