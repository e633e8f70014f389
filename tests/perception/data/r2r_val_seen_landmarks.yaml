# Real R2R-CE val_seen instructions (/work/shared/data/r2r_ce/val_seen), object landmarks marked by
# reading each instruction: the objects a follower must find, as the `rules` manager's `landmarks` name
# them (the open-vocabulary query). Annotation rules:
# - one entry per distinct object named in the instruction (a set per instruction; the manager's
#   sub-goal split is its own, so labels are compared per instruction, not per sub-instruction);
# - lowercase, singular, leading colour / size / material adjectives dropped (`white chair` -> chair);
# - rooms and areas (kitchen, bedroom, closet, sitting area, theater, porch, patio) and structure
#   (door, doorway, wall, window, stairs, steps, hallway, landing, corner, floor) are places, not
#   landmarks: the manager sends them to `places`, never to the query;
# - `a|b`: either spelling is the landmark (a modifier a reader may keep or drop), counted once;
# - `optional`: a noun that only describes a landmark (the sailboat in a picture of a sailboat) or is
#   too vague to search (furniture): extracting it is neither a hit nor a spurious label, missing it
#   is no miss.
# Typos stay as written in the text (`dinning`, `loves eta`); the landmark is what the writer meant.
# `episodes`: random.seed(7); random.sample(episodes, 64), the set the parser's fixes were developed on.
# `held_out`: random.seed(11); random.sample(the other episodes, 30), annotated after the fixes and
# measured once, no code changed after (an estimate on wording the fixes never saw). Never tuned
# against a test split.
episodes:
- episode_id: 332
  text: Exit the laundry room and turn left. Continue into the carpeted bedroom. Turn into the closet on the left
    and stop a couple of feet inside of it.
  landmarks: []
- episode_id: 155
  text: Exit the theater and take a right down the hallway. Continue past the large painting and take the next left
    into the bedroom. Stop when you get to the edge of the rug.
  landmarks:
  - painting
  - rug
- episode_id: 405
  text: Walk forward past the framed glass dividing wall on the left. Turn left past the dividing wall and walk
    past the wicker hamper on the right. Continue down the hallway and turn into the massage room on the right.
    Wait near the massage tables.
  landmarks:
  - hamper|wicker hamper
  - massage table
- episode_id: 667
  text: Turn around and go down the long hallway. Turn the right corner, and turn left into the bathroom.
  landmarks: []
- episode_id: 50
  text: TURN TO THE RIGHT UNTIL YOU THE DINNING TABLE IS ON THE RIGHT AND PILLARS ARE ON THE LEFT, WALK TOWARDS
    THE END OF THE TABLE, TURN RIGHT SO THE DINNING TABLE IS ON THE RIGHT AND A BREAKFAST BAR IS ON THE LEFT WITH
    A DOOR WAY IN FRONT OF YOU, WALK THOUGH THE DOORWAY INTO A SHORT HALLWAY, TURN SLIGHTLY TO THE RIGHT TOWARDS
    A HALL SINK ROOM WITH A PICTURE OF A SAILBOAT ON THE WALL.
  landmarks:
  - dinning table|dining table
  - pillar
  - table
  - breakfast bar
  - picture
  optional:
  - sailboat
- episode_id: 75
  text: Walk out of bedroom into hallway and turn left. Walk down hall to stairway. Walk down stairway and wait
    on bottom landing.
  landmarks: []
- episode_id: 549
  text: Exit bedroom, walk straight turning right at stairwell and enter bathroom on the left. Wait at toilet.
  landmarks:
  - toilet
- episode_id: 97
  text: Walk past curved sofa. Walk past bed. Wait at bathroom door threshold.
  landmarks:
  - sofa|curved sofa
  - bed
- episode_id: 375
  text: Turn right and exit the room. Once out go to the door to the right of the drum set. Stop once inside the
    room.
  landmarks:
  - drum set
- episode_id: 597
  text: Walk through the bathroom. Enter the dressing area outside of the bathroom. Stop between the closets on
    the right.
  landmarks: []
- episode_id: 60
  text: Exit the bathroom, turn right, then head straight down the hallway. Stop and wait at the second door on
    the right.
  landmarks: []
- episode_id: 520
  text: Leave the office and go left in the hallway. Stop before you reach the rug.
  landmarks:
  - rug
- episode_id: 220
  text: Go down the stairs and turn right, walking past the piano and up the two steps. Continue forward and walk
    down the 5 steps. Stop when you get down the steps.
  landmarks:
  - piano
- episode_id: 39
  text: Turn around, go past the bed, out the door and to the right. Go into the next door on the right. You'll
    see a snowman quilt on the bed. Wait right there.
  landmarks:
  - bed
  - quilt|snowman quilt
- episode_id: 89
  text: pass in front of couch, turn right after stairs, enter bedroom on far right.
  landmarks:
  - couch
- episode_id: 445
  text: Pass the sink and leave the laundry room. Enter the kitchen, and take a left. Walk out of the kitchen through
    the door on the right. Take a left, and enter the bedroom through the first door on the right. Stop in the doorway.
  landmarks:
  - sink
- episode_id: 429
  text: Walk inside towards the chairs and go straight through the sitting area into the kitchen area. Walk past
    the kitchen area and stop in front of the potted plant right next to the stairs.
  landmarks:
  - chair
  - plant|potted plant
- episode_id: 72
  text: Turn to the left and leave the bathroom. Continue down the hallway. When you get into a bedroom, you'll
    stop right by the picture of the sailboat. Wait there.
  landmarks:
  - picture
  optional:
  - sailboat
- episode_id: 247
  text: Go out of the door towards the large picture with a woman in a black dress, and turn right down the hall
    towards a room with shelves, a desk, and a globe. Wait in the doorway.
  landmarks:
  - picture
  - shelf
  - desk
  - globe
  optional:
  - woman
  - dress
- episode_id: 93
  text: Locate the fireplace. Walk in the opposite direction across the big dining room toward the window with shades.
    Stop before arriving at the table in front of the Exit sign.
  landmarks:
  - fireplace
  - table
  - exit sign
  optional:
  - shade
- episode_id: 565
  text: With the stairs to your right, walk straight down the hallway and into the blue bedroom at the end. Stop
    just after passing through the doorway.
  landmarks: []
- episode_id: 435
  text: Exit the shower and out of the bathroom into the home theater. Exit theater to the right and follow the
    carpet to reach the other bathroom on the right.
  landmarks:
  - shower
  - carpet
- episode_id: 61
  text: With the couch on your right go forward past the table and loves eta and take a right to go around the piano
    and take a left into the hallway on the left of the stairs if you are facing the stairs and stop in the doorway
    just inside the hall.
  landmarks:
  - couch
  - table
  - loveseat
  - piano
- episode_id: 580
  text: Turn right and exit the bathroom, turn right and go forward out of the bedroom, wait at the base of the
    stairs.
  landmarks: []
- episode_id: 127
  text: Take a left out of the room. Take a left and wait in the bedroom.
  landmarks: []
- episode_id: 229
  text: Turn to the right until you face the bedroom and a bed. Walk toward the bed and turn right toward the bedroom
    door. Turn right and walk into the hall and turn left. Walk to the top of the stairs.
  landmarks:
  - bed
- episode_id: 646
  text: Turn hard left to walk past the end of the bed, turn right at the fireplace and then exit the bedroom through
    the left doorway. Wait in the bathroom by the window.
  landmarks:
  - bed
  - fireplace
- episode_id: 643
  text: Enter the kitchen ahead of you and then immediately turn ninety degrees to the right. Continue forward until
    you can climb the three steps to your right, then veer left and continue parallel to the three steps to your
    left, entering the media room ahead.
  landmarks: []
- episode_id: 64
  text: Walk straight in between the area located by the fire place and furniture. Continue to walk into you run
    into a white chair with a pillow sitting on it. Make an immediate right and then immediate left which will take
    you out on the patio area and then wait there.
  landmarks:
  - fireplace|fire place
  - chair
  optional:
  - furniture
  - pillow
- episode_id: 591
  text: Exit the room. Turn left. Turn left again. Go past the green couch and then turn right. Wait near there.
  landmarks:
  - couch
- episode_id: 600
  text: Go up the stairs then turn left and go up the stairs. Wait near the marilyn monroe painting on the right
    wall.
  landmarks:
  - painting|marilyn monroe painting
- episode_id: 407
  text: Turn right at the white bookshelf. Wait next to the desk that is next to a set of stairs.
  landmarks:
  - bookshelf
  - desk
- episode_id: 51
  text: turn right towards hallway out of kitchen in hallway turn right to bathroom, stop in doorway facing sink.
  landmarks:
  - sink
- episode_id: 227
  text: Turn right and exit the bathroom into the bedroom. Once in the bedroom turn right and walk to the door leading
    out on your right. Once out the door turn left and walk to the top of the stairs and stop.
  landmarks: []
- episode_id: 48
  text: Walk down the porch steps and walk into the covered porch. Go inside the house and wait in front of the
    white couch by the window.
  landmarks:
  - couch
- episode_id: 571
  text: Walk out of the bedroom. Walk past the left side of the table and stop next to the chair and circle in the
    floor.
  landmarks:
  - table
  - chair
  optional:
  - circle
- episode_id: 137
  text: Walk all the way down the hallway to the second exit sign.
  landmarks:
  - exit sign
- episode_id: 297
  text: Exit the room.Turn left in the hall, away from the stairs. Walk into the wine room and stop.
  landmarks: []
- episode_id: 430
  text: Enter the house through the patio doors and walk through the living room. Then walk past the kitchen and
    enter the dinning room. Wait near the table.
  landmarks:
  - table
- episode_id: 148
  text: Go toward the bedroom door and exit into the living room. Go past the lamp and wait there.
  landmarks:
  - lamp
- episode_id: 554
  text: Enter the hallway and take a left. Go straight and go right at the end of the hall. Enter the room with
    the bear, and walk into the hall straight across. Enter the bedroom that is the first door on the right. Stop
    in the doorway.
  landmarks:
  - bear
- episode_id: 121
  text: Walk out of the kitchen into the dining room. Walk towards the doorway to the sitting room. Veer right to
    walk out of the sitting room to the foyer. Stop next to the blue chair.
  landmarks:
  - chair
- episode_id: 585
  text: Walk past the coffee table and through the entryway. Walk through the entryway across from the stairs and
    stop in from of the armoire.
  landmarks:
  - coffee table
  - armoire
- episode_id: 316
  text: Turn around and start to walk down the long pathway of wood floor. Once you are halfway past the bar, turn
    right and stop at the top of the stairs.
  landmarks:
  - bar
- episode_id: 574
  text: Exit bathroom, make a left, head down hallway, and stop next to table in room.
  landmarks:
  - table
- episode_id: 699
  text: Turn left and go into the room. Then turn left and go behind the kitchen table and stop in front of the
    range.
  landmarks:
  - kitchen table
  - range
- episode_id: 186
  text: Walk down the hall and past the stairs. Turn right and walk past the dining room table and chairs. Turn
    left and stop by the couch.
  landmarks:
  - dining room table|dining table
  - chair
  - couch
- episode_id: 106
  text: Turn right and walk along the laundry room area. Exit the area through the doorway on the right. Wait there.
  landmarks: []
- episode_id: 596
  text: Walk through the bathroom, past the sink and toilet. Stop in front of the counter with the two suitcase.
  landmarks:
  - sink
  - toilet
  - counter
  - suitcase
- episode_id: 655
  text: Wait by the fireplace in the dining area.
  landmarks:
  - fireplace
- episode_id: 193
  text: Exit the room and go past the sink and the tub, exit the bathroom and when you get to the dresser with two
    old suitcases wait there.
  landmarks:
  - sink
  - tub
  - dresser
  - suitcase
- episode_id: 382
  text: Walk out from behind the piano and towards the dining room table. Once you reach the table, turn left and
    enter the next room with a table. Once in that room, turn left and then stop in front of the mantle.
  landmarks:
  - piano
  - dining room table|dining table
  - table
  - mantle
- episode_id: 100
  text: Make a slight left and walk past the metal fan then walk past the red chair to your left. Walk through the
    entry way on your left and make a right and walk to and wait by the larg set of wooden locked style doors.
  landmarks:
  - fan
  - chair
- episode_id: 561
  text: Walk into the hallway and turn left. Walk up the stairs and walk straight. Walk up the stairs and stop at
    the top of the stairs.
  landmarks: []
- episode_id: 730
  text: Exit the bedroom and turn right. Go straight down the hall. Stop in front of the shower.
  landmarks:
  - shower
- episode_id: 65
  text: Move forward along the window into the living room, continue in front of the fire place towards the other
    side of the room, turn right at the sliding door, then turn left, stop after once outside.
  landmarks:
  - fireplace|fire place
- episode_id: 578
  text: Leave the bathroom and go right. Exit the bedroom onto the patio. Go to the stairs. Stop on the second stair
    from the bottom.
  landmarks: []
- episode_id: 62
  text: Walk to piano. Make right. Wait at door next to piano.
  landmarks:
  - piano
- episode_id: 634
  text: Walk past large doorway and turn left. Walk toward doorway near photos on the wall. Enter the doorway and
    walk past the bed. Enter the bathroom and wait.
  landmarks:
  - photo
  - bed
- episode_id: 211
  text: Go into the dining room and wait next to the piano.
  landmarks:
  - piano
- episode_id: 509
  text: Turn around and turn right by the bedroom. Go in the door immediately and go down the hall. Stop.
  landmarks: []
- episode_id: 697
  text: Walk straight towards the exit sign. Turn right at the hallway intersection. Turn left into the first room.
    Wait by the table.
  landmarks:
  - exit sign
  - table
- episode_id: 545
  text: Leave the rooftop by heading downstairs. Wait at the bottom of the stairway, directly in from of the two
    framed works of art.
  landmarks:
  - artwork|work of art|art
- episode_id: 438
  text: Exit bedroom, turn left and stop at double glass doors near stairs.
  landmarks: []
held_out:
- episode_id: 504
  text: Walk along stone path towards house. Enter through large glass doors. Walk to long black dining. table.
    Wait here.
  landmarks:
  - dining table|table
- episode_id: 630
  text: Walk into the door near the potted plants. Turn slight left, and wait next to the piano.
  landmarks:
  - plant|potted plant
  - piano
- episode_id: 518
  text: Turn to the right and walk towards the door passing by the cheetah painting.
  landmarks:
  - painting|cheetah painting
- episode_id: 503
  text: walk into the house with the pool on your left. stop at the black strip of tile on the floor.
  landmarks:
  - pool
  - strip|tile
- episode_id: 568
  text: Exit bedroom, make a right past stairs, and wait at green bathroom entrance.
  landmarks: []
- episode_id: 662
  text: Turn left and go up the stairs. Go through the doorway on the right. Stop in front of the bed.
  landmarks:
  - bed
- episode_id: 219
  text: Turn right at the staircase then walk up the two stone steps. Walk down the stairs by the curious cabinet.
    Stop next to the open doorway.
  landmarks:
  - cabinet|curious cabinet
- episode_id: 214
  text: Go out the door. Go left. Head past couches, and up the stair. Stop by the table.
  landmarks:
  - couch
  - table
- episode_id: 573
  text: Exit the room. Turn left and go down the hallway until you see three lounge chairs on the left. Wait there.
  landmarks:
  - lounge chair|chair
- episode_id: 530
  text: Walk forward to the end of the hall, then turn left. Enter the bedroom and wait near the chair.
  landmarks:
  - chair
- episode_id: 708
  text: Exit the laundry room and turn left. Walk down the hall, pass the cupboards, and pass the bedroom. Go to
    the room at the end of the hall and stop.
  landmarks:
  - cupboard
- episode_id: 690
  text: Walk out of the bathroom and turn left. Walk through the room and into the bedroom. Walk left out of the
    bedroom and stop at the top of the stairs.
  landmarks: []
- episode_id: 215
  text: With the washing machine and dryer on your left, move forward through the doorway and continue forward past
    the bathroom on your left. Stop once you've entered the room at the end of the hallway.
  landmarks:
  - washing machine
  - dryer
- episode_id: 113
  text: Take a right and walk out of the kitchen. Take a left and wait by the dining room table.
  landmarks:
  - dining room table|dining table
- episode_id: 498
  text: Go around the dining room table and head for the narrow archway in the dining room connecting the kitchen.
    Just you enter the kitchen stop and wait there.
  landmarks:
  - dining room table|dining table
- episode_id: 342
  text: Turn around and walk down the hall. Wait net to the foosball table.
  landmarks:
  - foosball table
- episode_id: 167
  text: exit the kitchen and go right. At the end of the hall turn right and go into the bedroom and wait there
    next to the guitar.
  landmarks:
  - guitar
- episode_id: 109
  text: Walk up the stairs and continue straight. Turn right and walk into the sitting room. Wait by the doorway.
  landmarks: []
- episode_id: 608
  text: Go into the room.Turn left and go past the tv. Go straight out the door. Continue straight until you get
    to a bedroom. Wait near the bed.
  landmarks:
  - tv
  - bed
- episode_id: 775
  text: Turn around and walk straight ahead down the hallway in front of you. At the end, turn right to enter the
    room beside the door leading outside. Stop once you enter the door.
  landmarks: []
- episode_id: 713
  text: Go indoors. Go past the wall with holes in it. Go past the large table with chairs. Turn right and wait
    there.
  landmarks:
  - table
  - chair
  optional:
  - hole
- episode_id: 44
  text: Walk down the hall. Turn right at the table. Turn left between the couch and the kitchen area. Go past the
    chair into the hall and go through the doorway on the right. Go left of the family photos into the bedroom.
    Stop just inside the doorway.
  landmarks:
  - table
  - couch
  - chair
  - photo|family photo
- episode_id: 671
  text: Walk forward toward the dining chair. Then turn left and walk toward the brown door. Turn right and continue
    walking past the stairs and into the doorway. Turn left into the doorway to the left. Keep walking and stop
    in front of the doorway on your right.
  landmarks:
  - dining chair|chair
- episode_id: 446
  text: Exit the room using the door on the right. Turn left and go through the kitchen. Go past the table and chairs
    and wait near the stairs on the right.
  landmarks:
  - table
  - chair
- episode_id: 734
  text: Go forward to the hall, turn left and then take your next right at the blue lips. Follow the railing and
    go to the left. Stop at the top of the stairs.
  landmarks:
  - lip|lips
  - railing
- episode_id: 692
  text: Go inside and exit the bedroom. Walk into the hall and pass the large painting. Stop in the bedroom.
  landmarks:
  - painting
- episode_id: 729
  text: Walk straight through the doorway and take a right. Walk straight through the bathroom and stop passed the
    sink.
  landmarks:
  - sink
- episode_id: 183
  text: Enter the building through the double doors and walk through the living area. Stop by the doorway to the
    hallway.
  landmarks: []
- episode_id: 702
  text: Walk past the couch, towards the white table, and go through the doorway. Turn left into room with sink
    and wait.
  landmarks:
  - couch
  - table
  - sink
- episode_id: 16
  text: Walk over the star tile into the bedroom and walk towards the bed. Walk around the bed, and stop next to
    the left set of windows.
  landmarks:
  - tile|star tile
  - bed
