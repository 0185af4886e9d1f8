<?xml version="1.0" encoding="UTF-8"?>
<!-- Many pitch accents after few gestures: the test bed for stroke expansion (rep) and oac.
     The accents of the un-gestured middle clause are reached only when rep > 0 pushes the
     horizon beyond the rheme. Tag activations are spread over (0, 1] so that raising oac keeps
     more tags (oac = 0.25 keeps 2, 0.5 keeps 3, 0.75 keeps all 5). -->
<utterance id="accents">
  <theme>
    <function name="greeting" activation="0.95">Good <emphasis>morning</emphasis></function> everyone.
  </theme>
  <rheme>
    We will <function name="emphasis" activation="0.6"><emphasis>build</emphasis></function> it
    <emphasis>step</emphasis> by <emphasis>step</emphasis>,
  </rheme>
  <theme>
    <emphasis>piece</emphasis> by <emphasis>piece</emphasis>, <emphasis>day</emphasis> after
    <emphasis>day</emphasis>, <emphasis>week</emphasis> after <emphasis>week</emphasis>.
  </theme>
  <rheme>
    It will be <function name="size:big" activation="0.8"><emphasis>enormous</emphasis></function>,
    and, believe me, <function name="negation" activation="0.3">nobody</function> will
    <emphasis>stop</emphasis> us.
  </rheme>
  <rheme>
    <function name="deictic:you" activation="0.45">You</function> will <emphasis>see</emphasis>
    it <emphasis>grow</emphasis>,
  </rheme>
  <theme>
    and <emphasis>grow</emphasis>, and <emphasis>grow</emphasis>, every <emphasis>single</emphasis>
    <emphasis>day</emphasis>.
  </theme>
</utterance>
