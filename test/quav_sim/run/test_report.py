"""The summary table's lines about lost agents."""

from quav_sim.run.report import lost_lines


def test_the_table_says_who_was_lost_and_whether_the_graph_fell_apart():
    assert lost_lines({'lost': []}) == []
    one = lost_lines({'lost': [{'agent': 'quav3', 't_s': 2.079, 'why': 'silent'}],
                      'parts': [['quav1', 'quav2', 'quav4']]})
    assert one == ['LOST: quav3 at t = 2.079 s: silent',
                   'the others fly on as one formation: quav1, quav2, quav4']
    two = lost_lines({'lost': [{'agent': 'a', 't_s': 1.0, 'why': 'x'},
                               {'agent': 'c', 't_s': 2.0, 'why': 'y'}],
                      'parts': [['b'], ['d']]})
    assert two[-1] == 'the graph fell apart into 2 parts, each its own formation: b; d'
