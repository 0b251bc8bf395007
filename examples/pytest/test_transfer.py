"""A scene file of one's own: the transfer axis of ``examples/transfer/transfer.toml`` (12 kg, a 25 mm cylinder).

The file's own task: 50 mm to 200 mm under its tuned servo, settling into the file's 0.3 mm band.
"""

from pathlib import Path

from pneumanip.testing import assert_settles

TRANSFER = Path(__file__).parent.parent / "transfer" / "transfer.toml"


def test_the_150mm_transfer_settles_into_its_band_within_1_5s(pneumanip_run):
    result = pneumanip_run(TRANSFER, duration_s="2s")
    assert_settles(result, "slide", within="1.5s")  # band: the file's axis' own (0.3 mm)


def test_it_settles_on_a_5_bar_supply_too(pneumanip_run):
    result = pneumanip_run(TRANSFER, duration_s="2s", overrides={"drives.slide.supply_gauge_pa": "5bar"})
    assert_settles(result, "slide", band="0.1mm", within="1.8s", overshoot="0.1mm")
