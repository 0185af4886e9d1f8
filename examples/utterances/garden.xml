<?xml version="1.0" encoding="UTF-8"?>
<!-- paper-study1 (examples/designs/paper-study1.toml; docs/design-format.md, "paper-study1"):
     five tags of graded activation, one in each interval the oac levels of an utterance base cut
     (0.4, 0.55, 0.7, 0.85, 1.0 keep tags above 0.6, 0.45, 0.3, 0.15, 0: 1, 2, 3, 4, 5 tags), so
     every oac pair changes how many are gestured. Two-handed lexemes sit in the 0.4 and 0.25 slots
     (the tags the half-size oac pairs remove and add), where a one-handed gesture changed too
     little on screen. Accents (<emphasis>) are placed for rep: early in
     the 0.9 gesture's clause (a stroke rep -0.5 keeps, rep -1 not), soon after the 0.4 anchor (rep
     0 keeps it, rep -0.5 not), and the short 0.55 clause is followed by a long one whose accents
     only a rep +1 horizon reaches ("How the utterances are built" there). -->
<utterance id="garden">
  <theme>
    <function name="greeting" activation="0.9"><emphasis>Hello</emphasis></function>, and a warm
    <emphasis>welcome</emphasis> to my <emphasis>garden</emphasis>.
  </theme>
  <rheme>
    It is <function name="approval" activation="0.1"><emphasis>perfect</emphasis></function> in the
    <emphasis>spring</emphasis> and <emphasis>summer</emphasis>,
  </rheme>
  <rheme>
    a <function name="shape:round" activation="0.55"><emphasis>round</emphasis></function>, deep pond,
  </rheme>
  <theme>
    and near it <function name="size:big" activation="0.25"><emphasis>huge</emphasis></function> old <emphasis>trees</emphasis>,
    and <emphasis>tall</emphasis> grass by the <emphasis>wall</emphasis>,
  </theme>
  <rheme>
    and <function name="certainty:uncertain" activation="0.4"><emphasis>maybe</emphasis></function>
    a <emphasis>bench</emphasis>, one <emphasis>day</emphasis>.
  </rheme>
</utterance>
