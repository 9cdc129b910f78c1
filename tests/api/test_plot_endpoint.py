"""POST /v1/plot: PNG and SVG figures of plans and of min-time comparisons; errors are 422."""

from __future__ import annotations

import pytest

from api.schemas import SEED_FOUR_THREE_FOUR, SEED_QUINTIC, SEED_SPLINE

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(data: bytes) -> tuple[int, int]:
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_plan_plot_is_a_png(client):
    response = client.post("/v1/plot", json=SEED_FOUR_THREE_FOUR)
    assert response.status_code == 200 and response.headers["content-type"] == "image/png"
    assert response.content.startswith(PNG_SIGNATURE)
    width, height = png_size(response.content)
    assert width >= 800 and height >= 600


def test_svg_carries_the_scaled_overlay_and_peak_labels(client):
    response = client.post("/v1/plot?format=svg", json=SEED_SPLINE)
    assert response.status_code == 200 and response.headers["content-type"].startswith("image/svg+xml")
    svg = response.text
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg
    # text is drawn as glyph paths; the labels survive as the SVG's text comments / ids
    assert "k = 1.2324" in svg and "3.6973" in svg
    assert "-308.11 @ 2.272 s" in svg and "-250 @ 2.568 s" in svg


def test_jerk_panel_makes_the_figure_taller(client):
    plain = client.post("/v1/plot", json=SEED_QUINTIC).content
    with_jerk = client.post("/v1/plot?jerk=true", json=SEED_QUINTIC).content
    assert png_size(with_jerk)[1] > png_size(plain)[1]


def test_min_time_overlay_names_every_method(client):
    svg = client.post("/v1/plot?kind=min-time&format=svg", json=SEED_QUINTIC).text
    for label in ("uniform_scaling  2.4028 s", "ruckig  2.0111 s", "toppra", "optimized_durations"):
        assert label in svg


@pytest.mark.parametrize(
    ("query", "body", "loc_part", "words"),
    [
        ("", {"method": "cubic_spline", "times": [0, 0], "positions": [0, 1]}, "cubic_spline", "strictly increasing"),
        (  # a min-time body takes no plan-only output field (basis): seed 000 without it
            "?kind=min-time",
            {k: v for k, v in SEED_FOUR_THREE_FOUR.items() if k != "basis"},
            "four_three_four",
            "limits needs at least one of velocity, acceleration or jerk",
        ),
        ("?format=gif", SEED_SPLINE, "format", "'png' or 'svg'"),
        ("?kind=movie", SEED_SPLINE, "kind", "'plan' or 'min-time'"),
        ("", {"method": "cubic_spline", "times": list(range(6000)), "positions": [0] * 6000}, "times", "at most 5000 knots"),
    ],
)
def test_bad_plot_requests_are_422(client, query, body, loc_part, words):
    response = client.post(f"/v1/plot{query}", json=body)
    assert response.status_code == 422
    detail = response.json()["detail"]
    assert any(words in d["msg"] and loc_part in d["loc"] for d in detail), detail


def test_a_list_body_is_422_not_500(client):
    assert client.post("/v1/plot", json=[1, 2]).status_code == 422
