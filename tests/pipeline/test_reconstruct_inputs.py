"""`dmvsnet reconstruct` states in its report which files of the photo folder it did not read."""
from support.photos import write_motorcycle_photos

from dmvsnet.cli.main import main


def test_the_report_names_the_files_that_are_not_photos(tmp_path):
    photos = write_motorcycle_photos(tmp_path / "photos")
    for extra in ("view1.png", "view2.png", "view3.png"):
        (photos / extra).unlink()  # the stereo pair: the quickest run
    (photos / "notes.txt").write_text("taken at noon")
    out = tmp_path / "out"
    assert main(["-q", "reconstruct", "--images", str(photos), "--out", str(out), "--max-size", "128",
                 "--threads", "1", "--max-features", "1000", "--adapt", "0"]) == 0
    html = (out / "report" / "index.html").read_text()
    assert "2 of 2 photos registered" in html
    assert "Not read as photos (1): notes.txt (not an image format read here (.txt))." in html
