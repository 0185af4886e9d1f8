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
<utterance id="journey">
  <theme>
    <function name="deictic:self" activation="0.9"><emphasis>I</emphasis></function> travelled
    <emphasis>north</emphasis> last <emphasis>winter</emphasis>.
  </theme>
  <rheme>
    <function name="size:big" activation="0.25"><emphasis>Huge</emphasis></function> old
    <emphasis>towns</emphasis> went by, and <emphasis>cold</emphasis> <emphasis>hills</emphasis>,
  </rheme>
  <rheme>
    and <function name="shape:round" activation="0.55"><emphasis>round</emphasis></function>, snowy <emphasis>mountains</emphasis>,
  </rheme>
  <theme>
    and yet it was <function name="negation" activation="0.1"><emphasis>nothing</emphasis></function> like the
    <emphasis>fields</emphasis> at <emphasis>home</emphasis>,
  </theme>
  <rheme>
    and, one morning, a lake <function name="emphasis:strong" activation="0.4"><emphasis>so</emphasis></function>
    <emphasis>blue</emphasis>, like a <emphasis>mirror</emphasis>.
  </rheme>
</utterance>
