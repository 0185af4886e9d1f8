<?xml version="1.0" encoding="UTF-8"?>
<!-- paper-study1 (examples/designs/paper-study1.toml; docs/design-format.md, "paper-study1"):
     five tags of graded activation, one in each interval the oac levels of an utterance base cut
     (0.4, 0.55, 0.7, 0.85, 1.0 keep tags above 0.6, 0.45, 0.3, 0.15, 0: 1, 2, 3, 4, 5 tags), so
     every oac pair changes how many are gestured. Two-handed lexemes sit in the 0.4 and 0.25 slots
     (the generic clip's last gesture and the tag oac's marginal pair adds), where a one-handed
     gesture gave too small a change on screen. Accents (<emphasis>) are placed for rep: one at
     least 0.4 s after the anchor of the 0.9 and 0.4 gestures (a stroke for rep -0.5 that rep -1
     lacks), and the short 0.55 clause is followed by a long clause whose accents only a rep +1
     horizon reaches. -->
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
