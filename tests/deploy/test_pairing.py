from acorn.deploy.pairing import ObservationPairer


def test_pair_is_returned_when_the_second_half_arrives_whatever_the_order():
    pairer: ObservationPairer[str, str] = ObservationPairer()
    assert pairer.add_image(20, "img20") is None
    pair = pairer.add_state(20, "js20")
    assert pair is not None and (pair.stamp_ns, pair.image, pair.state) == (20, "img20", "js20")
    assert pairer.add_state(40, "js40") is None
    pair = pairer.add_image(40, "img40")
    assert pair is not None and (pair.image, pair.state) == ("img40", "js40")


def test_halves_with_different_stamps_are_not_paired():
    pairer: ObservationPairer[str, str] = ObservationPairer()
    assert pairer.add_image(20, "img") is None
    assert pairer.add_state(40, "js") is None
    assert pairer.pending == 2


def test_older_pending_halves_are_dropped_when_a_newer_pair_completes():
    pairer: ObservationPairer[str, str] = ObservationPairer()
    pairer.add_image(20, "lost partner")
    pairer.add_state(40, "js40")
    assert pairer.add_image(40, "img40") is not None
    assert pairer.pending == 0
    assert pairer.dropped == 1


def test_a_half_older_than_the_last_pair_is_dropped_not_paired():
    pairer: ObservationPairer[str, str] = ObservationPairer()
    pairer.add_image(40, "img40")
    pairer.add_state(40, "js40")
    assert pairer.add_state(20, "late") is None
    assert pairer.add_image(20, "late") is None
    assert pairer.dropped == 2 and pairer.pending == 0


def test_pending_halves_are_bounded():
    pairer: ObservationPairer[str, str] = ObservationPairer(max_pending=3)
    for stamp in range(10):
        pairer.add_image(stamp, "img")
    assert pairer.pending == 3
    assert pairer.dropped == 7
    assert pairer.add_state(9, "js") is not None


def test_clear_allows_stamps_to_restart():
    pairer: ObservationPairer[str, str] = ObservationPairer()
    pairer.add_image(100, "a")
    pairer.add_state(100, "b")
    pairer.clear()
    pairer.add_image(0, "c")
    assert pairer.add_state(0, "d") is not None
