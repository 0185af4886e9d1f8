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
<utterance id="market">
  <theme>
    A <function name="size:big" activation="0.9"><emphasis>huge</emphasis></function>
    and warm <emphasis>welcome</emphasis> to the <emphasis>market</emphasis>!
  </theme>
  <rheme>
    We sell <function name="shape:round" activation="0.25"><emphasis>round</emphasis></function> cheeses,
    <emphasis>fresh</emphasis> bread, and <emphasis>fish</emphasis>,
  </rheme>
  <rheme>
    at <function name="size:small" activation="0.55"><emphasis>tiny</emphasis></function> prices,
  </rheme>
  <theme>
    and <function name="deictic:there" activation="0.1">over <emphasis>there</emphasis></function>,
    by the <emphasis>river</emphasis>, the <emphasis>flowers</emphasis>,
  </theme>
  <rheme>
    or else <function name="certainty:uncertain" activation="0.4"><emphasis>maybe</emphasis></function>
    a <emphasis>bit</emphasis> <emphasis>further</emphasis>.
  </rheme>
</utterance>
